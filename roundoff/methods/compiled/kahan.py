"""``kahan`` compiled: the scalar form of :func:`roundoff.methods.kahan.kahan_quantities`
(Kahan's sorted Heron products, his tetrahedron with the stable apex, identity (8)) and
of the sign filter of :func:`roundoff.kernels.signs.robust_signs`.

The rare cases the filter cannot decide need the exact integer evaluation, which is no
kernel's business: those rows are evaluated by the numpy form (row for row the same
computation), so every row is bit for bit the numpy form's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.jit import half_eps, kernel, like, np_maximum, np_minimum, tiny, writable
from roundoff.methods.compiled._shared import (
    NO_REAL,
    assemble,
    cross,
    dot,
    run,
    station,
    sub,
)

# The labellings of kernels.factorizations: per apex, (U, V, W, u, v, w) as indices
# into the edges (e01, e02, e03, e12, e13, e23).
_LABELS = ((5, 4, 3, 0, 1, 2), (5, 2, 1, 0, 3, 4), (4, 2, 0, 1, 3, 5), (3, 1, 0, 2, 4, 5))
_FACES = ((0, 1, 3), (0, 2, 4), (1, 2, 5), (3, 4, 5))


@kernel
def _sign(x: Any) -> int:
    """``np._sign(x).astype(np.int8)`` for the filter's decided values."""
    zero = like(x, 0.0)
    return 1 if x > zero else (-1 if x < zero else 0)


@kernel
def _facial(a: Any, b: Any, c: Any) -> Any:
    return (np_maximum(a, c) - b) + np_minimum(a, c)


@kernel
def _triangle16(a: Any, b: Any, c: Any) -> Any:
    hi_xy, lo_xy = np_maximum(a, b), np_minimum(a, b)
    x = np_maximum(hi_xy, c)
    z = np_minimum(lo_xy, c)
    y = np_maximum(lo_xy, np_minimum(hi_xy, c))
    return (x + (y + z)) * (z - (x - y)) * (z + (x - y)) * (x + (y - z))


@kernel
def _tetrahedron(edges: Any) -> Any:
    """(P, uvw, ok) of Kahan's formula with the stable apex; ``edges`` e01..e23."""
    best = 0
    least = edges[0]
    k = 0
    found_nan = False
    for f in range(4):
        a, b, c = edges[_FACES[f][0]], edges[_FACES[f][1]], edges[_FACES[f][2]]
        for val in (_facial(b, a, c), _facial(a, b, c), _facial(a, c, b)):
            if not found_nan:
                if val != val:
                    best, found_nan = k, True
                elif k == 0 or val < least:
                    best, least = k, val
            k += 1
    apex = 1 if best // 3 == 3 else 0
    lab = _LABELS[apex]
    U, V, W = edges[lab[0]], edges[lab[1]], edges[lab[2]]
    u, v, w = edges[lab[3]], edges[lab[4]], edges[lab[5]]
    X = _facial(w, U, v) * (U + v + w)
    x = _facial(U, v, w) * _facial(v, w, U)
    Y = _facial(u, V, w) * (V + w + u)
    y = _facial(V, w, u) * _facial(w, u, V)
    Z = _facial(v, W, u) * (W + u + v)
    z = _facial(W, u, v) * _facial(u, v, W)
    zero = like(x, 0.0)
    ok = np_minimum(np_minimum(x, y), z) >= zero and np_minimum(np_minimum(X, Y), Z) >= zero
    xi = np.sqrt(x * Y * Z)
    eta = np.sqrt(y * Z * X)
    zeta = np.sqrt(z * X * Y)
    lam = np.sqrt(x * y * z)
    P = (
        (xi + eta + zeta - lam)
        * (lam + xi + eta - zeta)
        * (eta + zeta + lam - xi)
        * (zeta + lam + xi - eta)
    )
    return P, u * v * w, ok


@kernel
def _trusted(m: Any, value: Any, depth: int) -> bool:
    """The filter of :func:`roundoff.kernels.signs._trusted`."""
    bound = like(m, 2.0 * depth) * half_eps(m) * m
    return abs(value) > bound and m > tiny(m) * like(m, 2.0**60) and np.isfinite(m)


@kernel
def _filtered_signs(p1: Any, p2: Any, p3: Any, r1: Any, r2: Any, r3: Any) -> Any:
    """Signs of B1 and B2 by the float filter, and whether it decided all three signs."""
    v1 = sub(p2, p1)
    v2 = sub(p3, p1)
    a1 = (abs(p2[0]) + abs(p1[0]), abs(p2[1]) + abs(p1[1]), abs(p2[2]) + abs(p1[2]))
    a2 = (abs(p3[0]) + abs(p1[0]), abs(p3[1]) + abs(p1[1]), abs(p3[2]) + abs(p1[2]))
    s12, s13, g = dot(v1, v1), dot(v2, v2), dot(v1, v2)
    m12, m13, mg = dot(a1, a1), dot(a2, a2), dot(a1, a2)
    q1, q2, q3 = r1 * r1, r2 * r2, r3 * r3
    E1 = s12 + q1 - q2
    E2 = s13 + q1 - q3
    mE1 = m12 + q1 + q2
    mE2 = m13 + q1 + q3
    b2 = s12 * E2 - E1 * g
    b1 = g * E2 - E1 * s13
    mb2 = m12 * mE2 + mE1 * mg
    mb1 = mg * mE2 + mE1 * m13
    D3g = s12 * s13 - g * g
    mD3g = m12 * m13 + mg * mg
    four = like(r1, 4.0)
    F = four * q1 * D3g + E1 * b1 - E2 * b2
    mF = four * q1 * mD3g + mE1 * mb1 + mE2 * mb2
    decided = _trusted(mb1, b1, 10) and _trusted(mb2, b2, 10) and _trusted(mF, F, 14)
    return _sign(b1), _sign(b2), decided


@kernel
def loop(stations: Any, ranges: Any, upper: Any, lower: Any, status: Any, undecided: Any) -> None:
    """The kernel: every case of the batch into ``upper``, ``lower``, ``status``.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In one float dtype (C order, writable).
    upper, lower : ndarray, shape (N, 3)
        Written: both branches.
    status : ndarray of uint8, shape (N,)
        Written: the flags the evaluation decides.
    undecided : ndarray of bool, shape (N,)
        Written: where the sign filter could not decide (the exact evaluation must).
    """
    for i in range(stations.shape[0]):
        p1 = station(stations, i, 0)
        p2 = station(stations, i, 1)
        p3 = station(stations, i, 2)
        v1 = sub(p2, p1)
        v2 = sub(p3, p1)
        v3 = sub(p3, p2)
        s12 = dot(v1, v1)
        s13 = dot(v2, v2)
        d12 = np.sqrt(s12)
        d13 = np.sqrt(s13)
        d23 = np.sqrt(dot(v3, v3))
        r1, r2, r3 = ranges[i, 0], ranges[i, 1], ranges[i, 2]
        quarter = like(r1, 0.25)
        D3 = _triangle16(d12, d13, d23) * quarter
        D124 = _triangle16(d12, r1, r2) * quarter
        D134 = _triangle16(d13, r1, r3) * quarter
        # Apex p4: u, v, w = r1, r2, r3 and U, V, W = |p2p3|, |p3p1|, |p1p2|.
        P, uvw, ok = _tetrahedron((d12, d13, r1, d23, r2, r3))
        D4 = P / ((uvw * uvw) * like(r1, 1024.0))
        zero = like(r1, 0.0)
        sqrt_D4 = np.sqrt(np_maximum(P, zero) if ok else zero) / (uvw * like(r1, 32.0))
        n = cross(v1, v2)
        if not ok:
            # Formula (12)'s Gram D4 where Kahan's formula is undefined.
            half = like(r1, 0.5)
            g = dot(v1, v2)
            s14, s24, s34 = r1 * r1, r2 * r2, r3 * r3
            e1 = ((s12 + s14) - s24) * half
            e2 = ((s13 + s14) - s34) * half
            D4 = (s14 * dot(n, n) + e1 * (g * e2 - e1 * s13)) - e2 * (s12 * e2 - e1 * g)
        B2_abs = np.sqrt(np_maximum(D3 * D124 - s12 * D4, zero))
        B1_abs = np.sqrt(np_maximum(D3 * D134 - s13 * D4, zero))
        s1, s2, decided = _filtered_signs(p1, p2, p3, r1, r2, r3)
        undecided[i] = not decided
        B1 = B1_abs * like(r1, s1)
        B2 = B2_abs * like(r1, s2)
        flags = assemble(p1, v1, v2, n, D3, B1, B2, D4, sqrt_D4, True, upper, lower, i)
        if not ok and flags == 0:
            flags |= NO_REAL
        status[i] = flags


def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches of formula (12) with Kahan's factorized area and volume, compiled.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        Bit for bit :func:`roundoff.methods.kahan.evaluate`'s.
    """
    from roundoff.methods.kahan import evaluate as numpy_form

    st = writable(stations)
    rg = writable(ranges)
    undecided = np.zeros(st.shape[0], dtype=np.bool_)
    out = run(lambda s, r, u, lo, f: loop(s, r, u, lo, f, undecided), st, rg)
    if undecided.any():
        rows = np.flatnonzero(undecided)
        with np.errstate(all="ignore"):
            exact_signs = numpy_form(st[rows], rg[rows])
        out.upper[rows], out.lower[rows], out.status[rows] = exact_signs
    return out
