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
from roundoff.kernels.jit import (
    half_eps,
    inline_kernel,
    kernel,
    like,
    np_maximum,
    np_minimum,
    tiny,
    writable,
)
from roundoff.methods.compiled._fused import fuse
from roundoff.methods.compiled._shared import (
    BLOCK,
    NO_REAL,
    assembled,
    block_station,
    cross,
    dot,
    from_block,
    row,
    run,
    sub,
    to_block,
    to_rows,
)

# Edges are indexed e01, e02, e03, e12, e13, e23; the faces and the per-apex labellings
# (U, V, W, u, v, w) written out below are roundoff.kernels.factorizations' _FACES and
# _LABELS (the bit-identity tests hold the two to each other).


@inline_kernel
def _sign(x: Any) -> int:
    """``np._sign(x).astype(np.int8)`` for the filter's decided values."""
    zero = like(x, 0.0)
    return 1 if x > zero else (-1 if x < zero else 0)


@inline_kernel
def _facial(a: Any, b: Any, c: Any) -> Any:
    return (np_maximum(a, c) - b) + np_minimum(a, c)


@inline_kernel
def _triangle16(a: Any, b: Any, c: Any) -> Any:
    hi_xy, lo_xy = np_maximum(a, b), np_minimum(a, b)
    x = np_maximum(hi_xy, c)
    z = np_minimum(lo_xy, c)
    y = np_maximum(lo_xy, np_minimum(hi_xy, c))
    return (x + (y + z)) * (z - (x - y)) * (z + (x - y)) * (x + (y - z))


@inline_kernel
def _consider(k: int, val: Any, best: int, least: Any, found_nan: bool) -> Any:
    """One step of np.argmin over the facial differences: the first NaN wins, else the
    first least value (selects, no branch)."""
    nan = val != val
    take = (not found_nan) & (nan | (k == 0) | (val < least))
    return (k if take else best), (val if take else least), found_nan | nan


@inline_kernel
def _stable_apex(e: Any) -> int:
    """0 or 1: the apex of Kahan's stable choice, from the least of the 12 facial
    differences of the faces (factorizations._FACES, three per face, in the numpy form's order)."""
    best, least, nan = 0, e[0], False
    # Face by face, written out: constant edge indices, no loop to vectorize.
    best, least, nan = _consider(0, _facial(e[1], e[0], e[3]), best, least, nan)
    best, least, nan = _consider(1, _facial(e[0], e[1], e[3]), best, least, nan)
    best, least, nan = _consider(2, _facial(e[0], e[3], e[1]), best, least, nan)
    best, least, nan = _consider(3, _facial(e[2], e[0], e[4]), best, least, nan)
    best, least, nan = _consider(4, _facial(e[0], e[2], e[4]), best, least, nan)
    best, least, nan = _consider(5, _facial(e[0], e[4], e[2]), best, least, nan)
    best, least, nan = _consider(6, _facial(e[2], e[1], e[5]), best, least, nan)
    best, least, nan = _consider(7, _facial(e[1], e[2], e[5]), best, least, nan)
    best, least, nan = _consider(8, _facial(e[1], e[5], e[2]), best, least, nan)
    best, least, nan = _consider(9, _facial(e[4], e[3], e[5]), best, least, nan)
    best, least, nan = _consider(10, _facial(e[3], e[4], e[5]), best, least, nan)
    best, least, nan = _consider(11, _facial(e[3], e[5], e[4]), best, least, nan)
    return 1 if best // 3 == 3 else 0


@inline_kernel
def _tetrahedron(edges: Any) -> Any:
    """(P, uvw, ok) of Kahan's formula with the stable apex; ``edges`` e01..e23."""
    first = _stable_apex(edges) == 0
    # factorizations._LABELS[0] and [1], chosen by selects.
    U = edges[5]
    V = edges[4] if first else edges[2]
    W = edges[3] if first else edges[1]
    u = edges[0]
    v = edges[1] if first else edges[3]
    w = edges[2] if first else edges[4]
    X = _facial(w, U, v) * (U + v + w)
    x = _facial(U, v, w) * _facial(v, w, U)
    Y = _facial(u, V, w) * (V + w + u)
    y = _facial(V, w, u) * _facial(w, u, V)
    Z = _facial(v, W, u) * (W + u + v)
    z = _facial(W, u, v) * _facial(u, v, W)
    zero = like(x, 0.0)
    ok = (np_minimum(np_minimum(x, y), z) >= zero) & (np_minimum(np_minimum(X, Y), Z) >= zero)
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


@inline_kernel
def _trusted(m: Any, value: Any, depth: int) -> bool:
    """The filter of :func:`roundoff.kernels.signs._trusted`."""
    bound = like(m, 2.0 * depth) * half_eps(m) * m
    return (abs(value) > bound) & (m > tiny(m) * like(m, 2.0**60)) & np.isfinite(m)


@inline_kernel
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
    decided = _trusted(mb1, b1, 10) & _trusted(mb2, b2, 10) & _trusted(mF, F, 14)
    return _sign(b1), _sign(b2), decided


@kernel
def block(W: Any, F: Any, U: Any, count: int) -> None:
    """The kernel over the first ``count`` cases of a block (:mod:`._shared`'s layout).

    No branch and no call: the compiler runs several cases at once.

    Parameters
    ----------
    W : ndarray, shape (18 · BLOCK,)
        Rows 0..11 the cases (stations, ranges); written: rows 12..17 both branches.
    F : ndarray of uint8, shape (BLOCK,)
        Written: the flags the evaluation decides.
    U : ndarray of uint8, shape (BLOCK,)
        Written: 1 where the sign filter could not decide (the exact evaluation must).
    count : int
        Cases in the block.
    """
    for c in range(count):
        p1 = block_station(W, 0, c)
        p2 = block_station(W, 1, c)
        p3 = block_station(W, 2, c)
        v1 = sub(p2, p1)
        v2 = sub(p3, p1)
        v3 = sub(p3, p2)
        s12 = dot(v1, v1)
        s13 = dot(v2, v2)
        d12 = np.sqrt(s12)
        d13 = np.sqrt(s13)
        d23 = np.sqrt(dot(v3, v3))
        r1, r2, r3 = W[row(9, c)], W[row(10, c)], W[row(11, c)]
        quarter = like(r1, 0.25)
        D3 = _triangle16(d12, d13, d23) * quarter
        D124 = _triangle16(d12, r1, r2) * quarter
        D134 = _triangle16(d13, r1, r3) * quarter
        # Apex p4: u, v, w = r1, r2, r3 and U, V, W = |p2p3|, |p3p1|, |p1p2|.
        P, uvw, ok = _tetrahedron((d12, d13, r1, d23, r2, r3))
        zero = like(r1, 0.0)
        sqrt_D4 = np.sqrt(np_maximum(P, zero) if ok else zero) / (uvw * like(r1, 32.0))
        n = cross(v1, v2)
        # Formula (12)'s Gram D4 where Kahan's formula is undefined (computed always,
        # used there only: a select, not a branch).
        half = like(r1, 0.5)
        g = dot(v1, v2)
        s14, s24, s34 = r1 * r1, r2 * r2, r3 * r3
        e1 = ((s12 + s14) - s24) * half
        e2 = ((s13 + s14) - s34) * half
        gram = (s14 * dot(n, n) + e1 * (g * e2 - e1 * s13)) - e2 * (s12 * e2 - e1 * g)
        D4 = P / ((uvw * uvw) * like(r1, 1024.0)) if ok else gram
        B2_abs = np.sqrt(np_maximum(D3 * D124 - s12 * D4, zero))
        B1_abs = np.sqrt(np_maximum(D3 * D134 - s13 * D4, zero))
        s1, s2, decided = _filtered_signs(p1, p2, p3, r1, r2, r3)
        U[c] = 0 if decided else 1
        B1 = B1_abs * like(r1, s1)
        B2 = B2_abs * like(r1, s2)
        flags, upper, lower = assembled(p1, v1, v2, n, D3, B1, B2, D4, sqrt_D4, True)
        to_rows(W, c, upper, lower)
        F[c] = flags | NO_REAL if (not ok) & (flags == 0) else flags


@kernel
def loop(stations: Any, ranges: Any, upper: Any, lower: Any, status: Any, undecided: Any) -> None:
    """The kernel over a batch, BLOCK cases at a time.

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
    n = stations.shape[0]
    W = np.empty(18 * BLOCK, dtype=stations.dtype)
    F = np.empty(BLOCK, dtype=np.uint8)
    U = np.empty(BLOCK, dtype=np.uint8)
    for start in range(0, n, BLOCK):
        count = min(BLOCK, n - start)
        to_block(stations, ranges, start, count, W)
        block(W, F, U, count)
        from_block(W, F, start, count, upper, lower, status)
        for c in range(count):
            undecided[start + c] = U[c] != 0


#: The block kernel in trilaterate's one-pass form (:mod:`._fused`).
fused = fuse(block, "kahan_fused")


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
