"""The frame algorithm of ``stable`` and ``compensated``, as scalar code over an arithmetic.

:func:`frame_loop` is the scalar form of :func:`roundoff.methods._frame.solve`, step for
step. Its arithmetic (``lift``, ``add``, ``mul``, … and ``zero``) are free names: the
loop is compiled twice (:func:`compile_over`), once over plain working-precision
operations (:mod:`._plain`) and once over double-word pairs (:mod:`._double_word`), so
the algorithm is written once here as it is once in numpy.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np

from roundoff.core.status import Status
from roundoff.kernels.jit import exp2i, frexp_exponent, kernel, like

# The loop's arithmetic by default: plain working precision. compile_over() replaces
# these names with another arithmetic's.
from roundoff.methods.compiled._plain import (
    add,
    diff,
    div,
    half,
    lead,
    lift,
    mul,
    neg,
    rounded,
    scale,
    sqrt,
    sub,
    twice,
    where,
    zero,
)

_OVERFLOW = int(Status.OVERFLOW)
_DEGENERATE = int(Status.DEGENERATE_STATIONS)
_NO_REAL = int(Status.NO_REAL_SOLUTION)


@kernel
def exponent_below_one(m: Any) -> int:
    """k with m · 2^k in [0.5, 1) (0 where m is 0 or not finite)."""
    if not (m > like(m, 0.0) and np.isfinite(m)):
        return 0
    return -frexp_exponent(m)


@kernel
def pow2(k: int, x: Any) -> Any:
    """2^k as two factors 2^⌊k/2⌋, 2^⌈k/2⌉ typed like ``x``, each representable."""
    h = k >> 1
    return (exp2i(h, x), exp2i(k - h, x))


@kernel
def pick(i: int, x0: Any, x1: Any, x2: Any) -> Any:
    return x0 if i == 0 else (x1 if i == 1 else x2)


@kernel
def scaled(P: Any, c: int, s: int, f: Any) -> Any:
    """Station s of case c scaled by the factors ``f``, as a 3-tuple."""
    return ((P[c, s, 0] * f[0]) * f[1], (P[c, s, 1] * f[0]) * f[1], (P[c, s, 2] * f[0]) * f[1])


@kernel
def squared_length(qi: Any, qj: Any, f: Any) -> Any:
    """|q_j - q_i|² of the edge scaled by the factors ``f`` (working precision)."""
    e0 = ((qj[0] - qi[0]) * f[0]) * f[1]
    e1 = ((qj[1] - qi[1]) * f[0]) * f[1]
    e2 = ((qj[2] - qi[2]) * f[0]) * f[1]
    return e0 * e0 + e1 * e1 + e2 * e2


def edge(qi: Any, qj: Any, m: int, f: Any) -> Any:
    """Component m of q_j - q_i in the loop's arithmetic, scaled by ``f``."""
    return scale(diff(qj[m], qi[m]), f)


def frame_loop(stations: Any, ranges: Any, upper: Any, lower: Any, status: Any) -> None:
    """The frame algorithm over every case of the batch, in the loop's arithmetic.

    It is long because it is the algorithm of :func:`roundoff.methods._frame.solve`, in
    the same five steps read top to bottom, so that the two can be read side by side.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In one float dtype.
    upper, lower : ndarray, shape (N, 3)
        Written: both branches.
    status : ndarray of uint8, shape (N,)
        Written: the flags.
    """
    for c in range(stations.shape[0]):
        # Indexed in place: a view per case (stations[c]) costs reference counting.
        P = stations
        R = (ranges[c, 0], ranges[c, 1], ranges[c, 2])
        # Step 1: exact scaling below 1, edges from the stations, lengths to about 1.
        big = max(max(R[0], R[1]), R[2])
        for s in range(3):
            for m in range(3):
                big = max(big, abs(P[c, s, m]))
        k1 = exponent_below_one(big)
        f1 = pow2(k1, R[0])
        q0 = scaled(P, c, 0, f1)
        q1 = scaled(P, c, 1, f1)
        q2 = scaled(P, c, 2, f1)
        rr = ((R[0] * f1[0]) * f1[1], (R[1] * f1[0]) * f1[1], (R[2] * f1[0]) * f1[1])
        longest = max(max(rr[0], rr[1]), rr[2])
        for m in range(3):
            longest = max(longest, abs(q1[m] - q0[m]))
            longest = max(longest, abs(q2[m] - q0[m]))
            longest = max(longest, abs(q2[m] - q1[m]))
        k2 = exponent_below_one(longest)
        f2 = pow2(k2, R[0])
        l01 = squared_length(q0, q1, f2)
        l02 = squared_length(q0, q2, f2)
        l12 = squared_length(q1, q2, f2)

        # Step 2: relabel. The longest edge (a, b), a with the smaller range; c opposite.
        c_idx = 2 if (l01 >= l02 and l01 >= l12) else (1 if l02 >= l12 else 0)
        end0 = 1 if c_idx == 0 else 0
        end1 = 1 if c_idx == 2 else 2
        swap = rr[end1] < rr[end0]
        a_idx = end1 if swap else end0
        b_idx = end0 if swap else end1
        odd = (b_idx - a_idx) % 3 == 2

        qa = pick(a_idx, q0, q1, q2)
        qb = pick(b_idx, q0, q1, q2)
        qc = pick(c_idx, q0, q1, q2)
        ab = (
            scale(diff(qb[0], qa[0]), f2),
            scale(diff(qb[1], qa[1]), f2),
            scale(diff(qb[2], qa[2]), f2),
        )
        ac = (
            scale(diff(qc[0], qa[0]), f2),
            scale(diff(qc[1], qa[1]), f2),
            scale(diff(qc[2], qa[2]), f2),
        )
        bc = (
            scale(diff(qc[0], qb[0]), f2),
            scale(diff(qc[1], qb[1]), f2),
            scale(diff(qc[2], qb[2]), f2),
        )
        ra = lift((rr[a_idx] * f2[0]) * f2[1])
        rb = lift((rr[b_idx] * f2[0]) * f2[1])
        rc = lift((rr[c_idx] * f2[0]) * f2[1])

        # Step 3: the frame.
        d = sqrt(add(add(mul(ab[0], ab[0]), mul(ab[1], ab[1])), mul(ab[2], ab[2])))
        ex = (div(ab[0], d), div(ab[1], d), div(ab[2], d))
        n = (
            sub(mul(ac[1], bc[2]), mul(ac[2], bc[1])),
            sub(mul(ac[2], bc[0]), mul(ac[0], bc[2])),
            sub(mul(ac[0], bc[1]), mul(ac[1], bc[0])),
        )
        nn = sqrt(add(add(mul(n[0], n[0]), mul(n[1], n[1])), mul(n[2], n[2])))
        ez = (div(n[0], nn), div(n[1], nn), div(n[2], nn))
        ey = (
            sub(mul(ez[1], ex[2]), mul(ez[2], ex[1])),
            sub(mul(ez[2], ex[0]), mul(ez[0], ex[2])),
            sub(mul(ez[0], ex[1]), mul(ez[1], ex[0])),
        )
        j = div(nn, d)
        i_a = add(add(mul(ex[0], ac[0]), mul(ex[1], ac[1])), mul(ex[2], ac[2]))
        i_b = add(add(mul(ex[0], bc[0]), mul(ex[1], bc[1])), mul(ex[2], bc[2]))

        # Step 4: in-plane coordinates of the point, from a (x) and from b (x_b).
        two_d = twice(d)
        half_d = half(d)
        t = div(mul(sub(ra, rb), add(ra, rb)), two_d)
        x = add(half_d, t)
        x_b = sub(t, half_d)
        jj = mul(j, j)
        two_j = twice(j)
        # y from the spheres of c and its nearer end e (step 1's squared lengths decide).
        from_b = pick(b_idx + c_idx - 1, l01, l02, l12) < pick(a_idx + c_idx - 1, l01, l02, l12)
        re = where(from_b, rb, ra)
        xe = where(from_b, x_b, x)
        ie = where(from_b, i_b, i_a)
        y = div(add(add(mul(sub(re, rc), add(re, rc)), mul(sub(ie, twice(xe)), ie)), jj), two_j)

        # Step 5: the height from the nearest sphere, a's or c's, relative to it.
        use_c = lead(rc) < lead(ra)
        ox = where(use_c, sub(xe, ie), x)
        oy = where(use_c, sub(y, j), y)
        rk = where(use_c, rc, ra)
        z2 = sub(mul(sub(rk, ox), add(rk, ox)), mul(oy, oy))
        k_idx = c_idx if use_c else a_idx

        lead_d, lead_nn, lead_z2 = lead(d), lead(nn), lead(z2)
        nought = like(lead_d, 0.0)
        degenerate = not (lead_d > nought) or not (lead_nn > nought)
        overflow = not (np.isfinite(lead_z2) or degenerate)
        flags = 0
        if degenerate:
            flags |= _DEGENERATE
        if overflow and not degenerate:
            flags |= _OVERFLOW
        if not degenerate and not overflow and lead_z2 < nought:
            flags |= _NO_REAL
        status[c] = flags
        z = sqrt(where(lead_z2 > nought, z2, zero(lead_z2)))

        unscale = pow2(-(k1 + k2), R[0])
        # An odd relabelling turned n around: the upper branch is then on the -n side.
        z = where(odd, neg(z), z)
        for m in range(3):
            inplane = add(mul(ox, ex[m]), mul(oy, ey[m]))
            up_lift = mul(z, ez[m])
            p = lift(P[c, k_idx, m])
            upper[c, m] = rounded(add(p, scale(add(inplane, up_lift), unscale)))
            lower[c, m] = rounded(add(p, scale(sub(inplane, up_lift), unscale)))


def compile_over(arithmetic: Any, name: str) -> Any:
    """:func:`frame_loop` compiled over an arithmetic module.

    Parameters
    ----------
    arithmetic : module
        Defines lift, diff, add, sub, mul, div, sqrt, half, twice, lead, where, scale,
        neg, rounded and zero as kernels.
    name : str
        The compiled loop's name (its on-disk cache is kept under it).

    Returns
    -------
    numba dispatcher
        ``loop(stations, ranges, upper, lower, status)``.
    """
    ops = {k: getattr(arithmetic, k) for k in _OPS}
    scope = dict(frame_loop.__globals__)
    scope.update(ops)
    # The edge helper is compiled over the same arithmetic, inside the same scope.
    helper = types.FunctionType(edge.__code__, scope, f"{name}_edge")
    helper.__qualname__ = f"{name}_edge"  # its own name: no cache entry is shared
    scope["edge"] = kernel(helper)
    fn = types.FunctionType(frame_loop.__code__, scope, name)
    fn.__qualname__ = name
    return kernel(fn)


_OPS = (
    "lift",
    "diff",
    "add",
    "sub",
    "mul",
    "div",
    "sqrt",
    "half",
    "twice",
    "lead",
    "where",
    "scale",
    "neg",
    "rounded",
    "zero",
)
