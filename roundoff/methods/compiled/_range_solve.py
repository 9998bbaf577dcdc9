"""The batch kernels of ``compensated_newton`` (:mod:`roundoff.multi.compensated`): per
case, the stations centred exactly, the start(s) chosen by their shape, and the damped
Newton of :mod:`._range_newton` run from each.

Stations spread in three dimensions (4 det S / tr³ S > FLAT, S their scatter) start from
the linearized least-squares point −S⁻¹v/2 (the adjugate of S, no eigenvalues). The
others go through S's eigenbasis (cyclic Jacobi): nearly collinear (σ₁ ≤ RING·σ₂) from
RING_STARTS angles about the line, in cylindrical coordinates; nearly coplanar
(σ₀ ≤ FLAT·σ₂, or exactly) from both sides of the plane; the lowest converged minimum
kept. Every operation is an IEEE one in a fixed order (no LAPACK, no libm beyond sqrt):
the answers do not depend on the machine.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.kernels.jit import half_eps, inline_kernel, kernel, like
from roundoff.kernels.llvm_ops import borrowed
from roundoff.methods.compiled._double_word import two_sum
from roundoff.methods.compiled._range_newton import MAX_ITER, _iterate, _spd_solve

#: σ₁ ≤ RING·σ₂ (eigenvalues of the centred stations' scatter S): nearly collinear, the
#: iteration runs in cylindrical coordinates about the stations' principal axis. (At 1e-4 a
#: float32 set with σ₁/σ₂ = 1.4e-4 went the Cartesian way and crawled to NOT_CONVERGED,
#: m_near_collinear n = 4, thin 1e-3; about the line all four starts converge in 5–11
#: steps. At 1e-3 and 1e-2 the 1,600 cases at thin 1e-3 and 0.1 come out alike.)
RING = 1e-2
#: σ₀ ≤ FLAT·σ₂: nearly coplanar, both mirror starts p ± t·ν are refined.
FLAT = 1e-2
#: Start angles about the line for nearly collinear stations (a ring may hold its
#: minimum anywhere; the linear estimate of the angle is noise there).
RING_STARTS = 4


@inline_kernel
def _eigen3(S: Any, w: Any, V: Any) -> None:
    """Eigenvalues (ascending, into w) and vectors (columns of V) of symmetric S by cyclic
    Jacobi; S is overwritten."""
    zero = like(S[0, 0], 0.0)
    one = like(S[0, 0], 1.0)
    u = half_eps(S[0, 0])
    for i in range(3):
        for j in range(3):
            V[i, j] = one if i == j else zero
    for _ in range(16):
        off = abs(S[0, 1]) + abs(S[0, 2]) + abs(S[1, 2])
        diag = abs(S[0, 0]) + abs(S[1, 1]) + abs(S[2, 2])
        if not (off > u * diag):
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = S[p, q]
            if apq == zero:
                continue
            theta = (S[q, q] - S[p, p]) / (like(apq, 2.0) * apq)
            t = one / (abs(theta) + np.sqrt(one + theta * theta))
            if theta < zero:
                t = -t
            c = one / np.sqrt(one + t * t)
            s = t * c
            for k in range(3):
                skp, skq = S[k, p], S[k, q]
                S[k, p] = c * skp - s * skq
                S[k, q] = s * skp + c * skq
            for k in range(3):
                spk, sqk = S[p, k], S[q, k]
                S[p, k] = c * spk - s * sqk
                S[q, k] = s * spk + c * sqk
            for k in range(3):
                vkp, vkq = V[k, p], V[k, q]
                V[k, p] = c * vkp - s * vkq
                V[k, q] = s * vkp + c * vkq
    for i in range(3):
        w[i] = S[i, i]
    for i in range(3):  # sort ascending, vectors along
        for j in range(2 - i):
            if w[j] > w[j + 1]:
                w[j], w[j + 1] = w[j + 1], w[j]
                for k in range(3):
                    V[k, j], V[k, j + 1] = V[k, j + 1], V[k, j]


def workspace(dtype: Any, n: int) -> tuple[Any, ...]:
    """The arrays the kernels work in, for n stations, in ``dtype``: the 19 of
    :func:`._range_newton._iterate` (w[15], w[16]: the low parts of its point and trial
    point; w[17]: the best point's, for the routes; w[18]: the case's station weights),
    then the centred stations' two parts, the centroid, the eigenvalues, the linear point,
    the eigenvectors, the axis, the point and the best point. Allocated by the caller, so
    that the kernels can borrow them (:data:`roundoff.kernels.llvm_ops.borrowed`): they live
    for the whole call."""
    v3, m3, vn, mn = ((3,), (3, 3), (n,), (n, 3))
    shapes: tuple[tuple[int, ...], ...] = (
        *(mn, mn, vn, vn, vn, v3, m3, m3, m3, m3, v3, v3, v3, vn, vn, v3, v3, v3, vn),
        *(mn, mn, v3, v3, v3, m3, v3, v3, v3),
    )
    arrays = tuple(np.empty(shape, dtype=dtype) for shape in shapes)
    arrays[18][:] = 1
    return arrays


@kernel
def _borrow(s: Any) -> Any:
    """The workspace's arrays as borrowed views: (the 19 of ``_iterate``, then the 9 of
    the batch loop)."""
    b = borrowed
    w = (
        b(s[0]), b(s[1]), b(s[2]), b(s[3]), b(s[4]), b(s[5]), b(s[6]), b(s[7]), b(s[8]),
        b(s[9]), b(s[10]), b(s[11]), b(s[12]), b(s[13]), b(s[14]), b(s[15]), b(s[16]),
        b(s[17]), b(s[18]),
    )  # fmt: skip
    own = (b(s[19]), b(s[20]), b(s[21]), b(s[22]), b(s[23]), b(s[24]), b(s[25]), b(s[26]))
    return w, own, b(s[27])


@inline_kernel
def _centre(a: Any, hi: Any, lo: Any, cen: Any) -> Any:
    """The centroid (into cen) and the stations relative to it as exact pairs hi + lo;
    returns the largest ‖hi‖."""
    n = a.shape[0]
    zero = like(a[0, 0], 0.0)
    for k in range(3):
        s = zero
        for i in range(n):
            s += a[i, k]
        cen[k] = s / like(a[0, 0], n)
    big = zero
    for i in range(n):
        t = zero
        for k in range(3):
            hi[i, k], lo[i, k] = two_sum(a[i, k], -cen[k])
            t += hi[i, k] * hi[i, k]
        big = max(big, t)
    return np.sqrt(big)  # the square root is monotonic: the largest root, one root


@inline_kernel
def _scatter(hi: Any, r: Any, S: Any, v: Any) -> Any:
    """S = Σhᵢhᵢᵀ and v = Σbᵢhᵢ (into S, v), bᵢ = rᵢ² − ‖hᵢ‖²; returns B/n, B = Σbᵢ:
    ‖x‖² at the squared-range minimizer of coplanar stations (the hard case's
    constraint). The linearized least-squares point is −S⁻¹v/2."""
    n = hi.shape[0]
    zero = like(r[0], 0.0)
    # In scalars, not in S and v: the compiler cannot keep array entries in registers
    # across the stores of a loop (the arrays might overlap). The same operations in the
    # same order, so the same bits (S[c, a] is S[a, c]: the products commute exactly).
    s00 = s01 = s02 = s11 = s12 = s22 = v0 = v1 = v2 = B = zero
    for i in range(n):
        h0, h1, h2 = hi[i, 0], hi[i, 1], hi[i, 2]
        bi = r[i] * r[i] - (h0 * h0 + h1 * h1 + h2 * h2)
        B += bi
        v0, v1, v2 = v0 + bi * h0, v1 + bi * h1, v2 + bi * h2
        s00, s01, s02 = s00 + h0 * h0, s01 + h0 * h1, s02 + h0 * h2
        s11, s12, s22 = s11 + h1 * h1, s12 + h1 * h2, s22 + h2 * h2
    v[0], v[1], v[2] = v0, v1, v2
    S[0, 0], S[0, 1], S[0, 2] = s00, s01, s02
    S[1, 0], S[1, 1], S[1, 2] = s01, s11, s12
    S[2, 0], S[2, 1], S[2, 2] = s02, s12, s22
    return B / like(r[0], n)


@kernel
def _well_spread(S: Any) -> bool:
    """σ₀ > FLAT·σ₂ for sure: 4 det S / tr(S)³ bounds σ₀/σ₂ from below (σ₁σ₂ ≤ tr²/4,
    σ₂ ≤ tr), so no eigenvalues are needed for stations spread in three dimensions."""
    tr = S[0, 0] + S[1, 1] + S[2, 2]
    det = (
        S[0, 0] * (S[1, 1] * S[2, 2] - S[1, 2] * S[2, 1])
        - S[0, 1] * (S[1, 0] * S[2, 2] - S[1, 2] * S[2, 0])
        + S[0, 2] * (S[1, 0] * S[2, 1] - S[1, 1] * S[2, 0])
    )
    return bool(like(tr, 4.0) * det > like(tr, FLAT) * tr * tr * tr)


@inline_kernel
def _certainly_spread(ev: Any, n: int) -> bool:
    """Neither coplanar nor collinear as the shape flags would say (σ₀ or σ₁ within n·u
    of σ₂, :func:`roundoff.multi._common.shape_flags`), for sure from S's eigenvalues
    λ = σ²: λ₀, λ₁ > ((64 n u)² + 64 u)·λ₂ clears the flags' threshold (n u)² with room
    for the eigenvalues' own rounding (a few u·λ₂) and the two centrings' difference."""
    u = half_eps(ev[0])
    thr = (like(u, 64.0 * n) * u) ** 2 + like(u, 64.0) * u
    return bool(ev[0] > thr * ev[2] and ev[1] > thr * ev[2])


@inline_kernel
def _eigen_start(S: Any, v: Any, ev: Any, V: Any, y: Any) -> None:
    """S's eigenvalues (ascending, into ev) and vectors (V's columns; S overwritten), and
    the linearized point's coordinates in that basis (into y; 0 along a null direction)."""
    zero = like(v[0], 0.0)
    _eigen3(S, ev, V)
    for j in range(3):
        wj = V[0, j] * v[0] + V[1, j] * v[1] + V[2, j] * v[2]
        y[j] = -wj / (like(v[0], 2.0) * ev[j]) if ev[j] > zero else zero


@inline_kernel
def _keep(best: Any, x: Any, w: Any, conv: bool, F: Any, bconv: bool, bF: Any) -> Any:
    """Keep x, and the low part :func:`_iterate` left in w[15], as best (its low part in
    w[17]) if it beats the best so far (converged first, then the lower Σρ²)."""
    if (conv and not bconv) or (conv == bconv and F < bF) or not np.isfinite(bF):
        for k in range(3):
            best[k] = x[k]
            w[17][k] = w[15][k]
        return conv, F
    return bconv, bF


@inline_kernel
def _ring_route(
    best: Any, x: Any, E: Any, V: Any, y: Any, sq: Any, size: Any, hi: Any, lo: Any, r: Any, w: Any
) -> Any:
    """Nearly collinear stations: s from the linear point, ρ from ‖x‖² = B/n, the angle
    RING_STARTS ways (the quarter turns are exact), each in cylindrical coordinates about
    the principal axis; the best into ``best``. Returns (converged, iterations + 1000
    per start beyond the first)."""
    zero = like(size, 0.0)
    for k in range(3):
        E[k] = V[k, 2]
        best[k] = zero
        w[17][k] = zero
    rad2 = sq - y[2] * y[2]
    rad = np.sqrt(rad2) if rad2 > zero else like(size, 1e-3) * size
    d0 = np.sqrt(y[0] * y[0] + y[1] * y[1])
    c0 = y[0] / d0 if d0 > zero else zero
    s0 = y[1] / d0 if d0 > zero else like(size, 1.0)
    bconv, bF, total = False, like(size, np.inf), 0
    for j in range(RING_STARTS):
        cj = c0 if j == 0 else -s0 if j == 1 else -c0 if j == 2 else s0
        sj = s0 if j == 0 else c0 if j == 1 else -s0 if j == 2 else -c0
        for k in range(3):
            x[k] = y[2] * V[k, 2] + rad * (cj * V[k, 0] + sj * V[k, 1])
        conv, F, its = _iterate(x, E, True, hi, lo, r, size, w, MAX_ITER)
        total += its + (1000 if j else 0)
        bconv, bF = _keep(best, x, w, conv, F, bconv, bF)
    return bconv, total


@inline_kernel
def _flat_route(
    best: Any, x: Any, E: Any, V: Any, y: Any, sq: Any, size: Any, hi: Any, lo: Any, r: Any, w: Any
) -> Any:
    """Nearly coplanar stations: both sides of the plane, p ± t·ν with t from ‖x‖² = B/n
    (lifted off the plane, whose out-of-plane gradient vanishes for coplanar stations);
    the best into ``best``. Returns (converged, iterations + 1000 for the second start)."""
    zero = like(size, 0.0)
    t2 = sq - y[1] * y[1] - y[2] * y[2]
    t = max(np.sqrt(t2) if t2 > zero else zero, like(size, 1e-3) * size)
    bconv, bF, total = False, like(size, np.inf), 0
    for k in range(3):
        best[k] = zero
        w[17][k] = zero
    for side in (1.0, -1.0):
        for k in range(3):
            x[k] = y[1] * V[k, 1] + y[2] * V[k, 2] + like(size, side) * t * V[k, 0]
        conv, F, its = _iterate(x, E, False, hi, lo, r, size, w, MAX_ITER)
        total += its + (1000 if side < 0 else 0)
        bconv, bF = _keep(best, x, w, conv, F, bconv, bF)
    return bconv, total


def solve_batch(
    st: Any,
    rg: Any,
    wts: Any,
    coplanar: Any,
    collinear: Any,
    normal: Any,
    up: Any,
    low: Any,
    code: Any,
    iters: Any,
    defer: bool = False,
) -> None:
    """Every case of a batch (:func:`_solve_batch`), in a workspace of its own."""
    scratch = workspace(rg.dtype, rg.shape[1])
    _solve_batch(st, rg, wts, coplanar, collinear, normal, up, low, code, iters, defer, scratch)


@kernel
def _solve_batch(
    st: Any,
    rg: Any,
    wts: Any,
    coplanar: Any,
    collinear: Any,
    normal: Any,
    up: Any,
    low: Any,
    code: Any,
    iters: Any,
    defer: bool,
    scratch: Any,
) -> None:
    """Every case of a batch: stations (N, n, 3), ranges (N, n), station weights (N, n)
    (or (1, n), one row for all) of the objective Σwᵢρᵢ² (all 1: unweighted, the same
    bits), the batch's shape flags and plane normals, and a workspace (:func:`workspace`);
    writes both branches (N, 3), a code per case (N,): 0 converged,
    1 not converged (the best point kept), 2 no answer (collinear, or not finite), 3 left
    for a second call (``defer``: stations whose scatter's eigenvalues do not show them
    certainly neither coplanar nor collinear, which need the shape flags), and the Newton
    iterations it took (N,), over all its starts (+1000 per start beyond the first, so
    that the route shows)."""
    N, n = rg.shape
    w, (hi, lo, cen, ev, y, V, E, x), best = _borrow(scratch)
    for c in range(N):
        finite = True
        for i in range(n):
            finite &= np.isfinite(rg[c, i])
            for k in range(3):
                finite &= np.isfinite(st[c, i, k])
        if collinear[c] or not finite:
            for k in range(3):
                up[c, k], low[c, k] = np.nan, np.nan
            code[c] = 2
            continue
        size = _centre(st[c], hi, lo, cen)
        r = rg[c]
        for i in range(n):
            w[18][i] = wts[c if wts.shape[0] > 1 else 0, i]
        S, v = w[6], w[5]
        sq = _scatter(hi, r, S, v)
        if not coplanar[c] and _well_spread(S):
            for k in range(3):
                y[k] = -v[k] / like(size, 2.0)
            if _spd_solve(S, y, best):
                bconv, _, its = _iterate(best, E, False, hi, lo, r, size, w, MAX_ITER)
                code[c] = 0 if bconv else 1
                iters[c] = its
                for k in range(3):
                    up[c, k] = best[k] + cen[k]
                    low[c, k] = up[c, k]
                continue
        _eigen_start(S, v, ev, V, y)
        if defer and not _certainly_spread(ev, n):
            code[c] = 3
            continue
        if ev[1] <= like(size, RING) * ev[2]:
            bconv, its = _ring_route(best, x, E, V, y, sq, size, hi, lo, r, w)
        elif coplanar[c] or ev[0] <= like(size, FLAT) * ev[2]:
            bconv, its = _flat_route(best, x, E, V, y, sq, size, hi, lo, r, w)
        else:
            for k in range(3):
                best[k] = y[0] * V[k, 0] + y[1] * V[k, 1] + y[2] * V[k, 2]
            bconv, _, its = _iterate(best, E, False, hi, lo, r, size, w, MAX_ITER)
            for k in range(3):
                w[17][k] = w[15][k]
        iters[c] = its
        code[c] = 0 if bconv else 1
        # Coplanar stations: the mirror image in their plane (through the centroid) is a
        # minimizer as well, with the same objective.
        h = best[0] * normal[c, 0] + best[1] * normal[c, 1] + best[2] * normal[c, 2]
        for k in range(3):
            # best + its low part (about a line a double word) + cen, rounded once.
            s, e = two_sum(best[k], cen[k])
            up[c, k] = s + (e + w[17][k])
            m = best[k] - like(size, 2.0) * h * normal[c, k] if coplanar[c] else best[k]
            low[c, k] = m + cen[k] if coplanar[c] else up[c, k]


def refine_batch(
    st: Any, rg: Any, wts: Any, starts: Any, max_iter: int, out: Any, conv: Any
) -> None:
    """Damped Newton from given starts (:func:`_refine_batch`), in a workspace of its own."""
    scratch = workspace(rg.dtype, rg.shape[1])
    _refine_batch(st, rg, wts, starts, max_iter, out, conv, scratch)


@kernel
def _refine_batch(
    st: Any, rg: Any, wts: Any, starts: Any, max_iter: int, out: Any, conv: Any, scratch: Any
) -> None:
    """Damped Newton from given starts (N, 3), for the side search (station weights wts
    as for :func:`solve_batch`): the points reached
    (N, 3) and whether each converged (N,), starts and points relative to the stations'
    centroid (the left-to-right mean, as numpy's). Cylindrical coordinates about nearly
    collinear stations, Cartesian ones elsewhere."""
    N, n = rg.shape
    w, (hi, lo, cen, ev, y, V, E, x), _ = _borrow(scratch)
    for k in range(3):
        E[k] = like(rg[0, 0], 0.0)
    for c in range(N):
        size = _centre(st[c], hi, lo, cen)
        for i in range(n):
            w[18][i] = wts[c if wts.shape[0] > 1 else 0, i]
        for k in range(3):
            x[k] = starts[c, k]
        # About a nearly straight line, in cylindrical coordinates as the solver does (a
        # Cartesian search from the mirror image crawls along the ring).
        S, v = w[6], w[5]
        _scatter(hi, rg[c], S, v)
        cyl = False
        if not _well_spread(S):
            _eigen_start(S, v, ev, V, y)
            cyl = ev[1] <= like(size, RING) * ev[2]
            for k in range(3):
                E[k] = V[k, 2]
        ok, _, _ = _iterate(x, E, cyl, hi, lo, rg[c], size, w, max_iter)
        conv[c] = ok
        for k in range(3):
            out[c, k] = x[k] + w[15][k]
