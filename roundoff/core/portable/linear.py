"""Sums, dot products, norms, matrix-vector products, a small linear solve and singular
values in a fixed order of elementwise operations (no BLAS, no LAPACK)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.background import COMPILES
from roundoff.core.portable.elementary import exp_in, log_in

FloatArray = npt.NDArray[np.float64]

#: Compiled twins (same operations, same order, same bits) registered by a higher layer
#: (:mod:`roundoff.kernels.small_linear`): name → (function, prepare(dtype)).
_COMPILED: dict[str, tuple[Callable[..., Any], Callable[[np.dtype[Any]], None]]] = {}


def register_compiled(
    name: str, fn: Callable[..., Any], prepare: Callable[[np.dtype[Any]], None]
) -> None:
    """Use ``fn`` for ``name`` ("solve" or "one_sided") once it has compiled for a dtype.

    Parameters
    ----------
    name : str
    fn : callable
        The compiled twin; it must give the numpy form's bits.
    prepare : callable
        Compiles it (or loads it from the cache) for one dtype.
    """
    _COMPILED[name] = (fn, prepare)


def prepare_compiled() -> None:
    """Compile (or load from the cache) every registered twin, float32 and float64, now."""
    for name, (_, prepare) in list(_COMPILED.items()):
        for dt in (np.dtype(np.float32), np.dtype(np.float64)):
            COMPILES.ready((name, dt.name), functools.partial(prepare, dt), wait=True)


def _compiled(name: str, dt: np.dtype[Any]) -> Callable[..., Any] | None:
    """The compiled twin of ``name`` if it is ready for ``dt`` (else its compiling starts)."""
    entry = _COMPILED.get(name)
    if entry is None or dt not in (np.dtype(np.float32), np.dtype(np.float64)):
        return None
    fn, prepare = entry
    return fn if COMPILES.ready((name, dt.name), lambda: prepare(dt)) else None


def total(x: npt.ArrayLike, axis: int = -1) -> FloatArray:
    """Sum along one axis, left to right (a fixed order on every machine).

    Parameters
    ----------
    x : array-like
    axis : int

    Returns
    -------
    ndarray
        The input's shape without ``axis``.
    """
    a = np.asarray(x)
    ax = axis % a.ndim
    n = a.shape[ax]
    if n == 0:
        return np.zeros(a.shape[:ax] + a.shape[ax + 1 :], dtype=a.dtype)
    lead: tuple[Any, ...] = (slice(None),) * ax
    acc = a[(*lead, 0)].copy()
    for i in range(1, n):
        acc = acc + a[(*lead, i)]
    return acc


def dot(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """Σ a_i b_i over the last axis, left to right (no BLAS).

    Parameters
    ----------
    a, b : array-like, broadcastable, shape (..., k)

    Returns
    -------
    ndarray, shape (...)
    """
    return total(np.asarray(a) * np.asarray(b), axis=-1)


def norm(v: npt.ArrayLike, axis: int = -1) -> FloatArray:
    """Euclidean norm along one axis: sqrt of the left-to-right sum of squares.

    Parameters
    ----------
    v : array-like
    axis : int

    Returns
    -------
    ndarray
    """
    a = np.asarray(v)
    return np.sqrt(total(a * a, axis=axis))


def matvec(m: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
    """(…, r, c) matrices times (…, c) vectors, each entry a left-to-right sum.

    Parameters
    ----------
    m : array-like, shape (..., r, c)
    v : array-like, shape (..., c)

    Returns
    -------
    ndarray, shape (..., r)
    """
    mm, vv = np.asarray(m), np.asarray(v)
    return total(mm * vv[..., None, :], axis=-1)


def _pivot(M: npt.NDArray[Any], j: int, rows: npt.NDArray[Any], *others: npt.NDArray[Any]) -> Any:
    """Partial pivoting at column j: the first largest |M[:, i, j]|, i ≥ j, swapped into
    row j of M and of every array in ``others``. Returns whether rows moved."""
    piv = j + np.argmax(np.abs(M[:, j:, j]), axis=1)
    for a in (M, *others):
        top, other = a[rows, j].copy(), a[rows, piv].copy()
        a[rows, j], a[rows, piv] = other, top
    return piv != j


def _working(a: npt.ArrayLike) -> np.dtype[Any]:
    """float32 stays float32; everything else is computed in float64."""
    dt = np.asarray(a).dtype
    return dt if dt in (np.dtype(np.float32), np.dtype(np.float64)) else np.dtype(np.float64)


def _rotations(m: npt.NDArray[Any]) -> tuple[npt.NDArray[Any], list[tuple[int, int]]]:
    """Jacobi's starting rotations (identities, one per matrix of m) and its pair order."""
    k = m.shape[-1]
    v = np.broadcast_to(np.eye(k, dtype=m.dtype), (*m.shape[:-2], k, k)).copy()
    return v, [(p, q) for p in range(k) for q in range(p + 1, k)]


def _one_sided(a: npt.ArrayLike, sweeps: int) -> tuple[npt.NDArray[Any], npt.NDArray[Any]]:
    """One-sided Jacobi's rotated columns A·V and the rotations V (unsorted)."""
    u = np.array(a, dtype=_working(a), copy=True, order="C")
    v, pairs = _rotations(u)
    fast = _compiled("one_sided", u.dtype)
    if fast is not None:
        k = u.shape[-1]
        fast(u.reshape(-1, *u.shape[-2:]), v.reshape(-1, k, k), sweeps)  # views: in place
        return u, v
    f = u.dtype.type
    converged = f(np.finfo(u.dtype).eps / 2)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for _ in range(sweeps):
            rotated = False
            for p, q in pairs:
                up, uq = u[..., :, p], u[..., :, q]
                alpha = total(up * up, axis=-1)
                beta = total(uq * uq, axis=-1)
                gamma = total(up * uq, axis=-1)
                act = np.abs(gamma) > converged * (np.sqrt(alpha) * np.sqrt(beta))
                if not act.any():
                    continue
                rotated = True
                g = np.where(act, gamma, f(1))
                zeta = (beta - alpha) / (f(2) * g)
                sign = np.where(zeta >= 0, f(1), f(-1))
                t = sign / (np.abs(zeta) + np.sqrt(f(1) + zeta * zeta))
                t = np.where(np.isfinite(zeta), t, f(0))
                cs = np.where(act, f(1) / np.sqrt(f(1) + t * t), f(1))
                sn = np.where(act, cs * t, f(0))
                for m in (u, v):
                    mp, mq = m[..., :, p].copy(), m[..., :, q]
                    m[..., :, p] = cs[..., None] * mp - sn[..., None] * mq
                    m[..., :, q] = sn[..., None] * mp + cs[..., None] * mq
            if not rotated:
                break
    return u, v


def singular_values(a: npt.ArrayLike, sweeps: int = 12) -> tuple[FloatArray, FloatArray]:
    """Singular values and right singular vectors of (…, m, k) matrices by one-sided
    Jacobi (Hestenes), with a bounded number of sweeps and a fixed rotation order.

    One-sided Jacobi orthogonalises the columns by plane rotations; it is backward stable
    like LAPACK's SVD, and more accurate on graded matrices (Demmel & Veselić, "Jacobi's
    method is more accurate than QR", SIAM J. Matrix Anal. Appl. 13(4), 1992), but it is
    made of elementwise operations only.

    Parameters
    ----------
    a : array-like, shape (..., m, k)
    sweeps : int
        At most this many rounds over the column pairs (convergence is
        quadratic; the loop ends as soon as no pair needs a rotation, i.e. every
        |a_p · a_q| ≤ (u of the dtype) ‖a_p‖ ‖a_q‖).

    Returns
    -------
    tuple of ndarray
        σ (..., k) in decreasing order, and V (..., k, k) whose columns are the
        matching right singular vectors; float32 input is computed in float32.
    """
    u, v = _one_sided(a, sweeps)
    sigma = norm(u, axis=-2)
    order = np.argsort(-sigma, axis=-1, kind="stable")
    sigma = np.take_along_axis(sigma, order, axis=-1)
    v = np.take_along_axis(v, order[..., None, :], axis=-1)
    return sigma, v


def solve(A: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """Batched A x = b by Gaussian elimination with partial pivoting, elementwise.

    Parameters
    ----------
    A : array-like, shape (N, k, k)
    b : array-like, shape (N, k)

    Returns
    -------
    ndarray, shape (N, k)
        NaN rows where a pivot is exactly zero (a singular matrix); float32 when both
        inputs are float32.
    """
    dt = np.result_type(_working(A), _working(b))
    M = np.array(A, dtype=dt, copy=True)
    x = np.array(b, dtype=dt, copy=True)
    fast = _compiled("solve", dt)
    if fast is not None:
        return fast(np.ascontiguousarray(M), np.ascontiguousarray(x))
    N, k = x.shape
    rows = np.arange(N)
    bad = np.zeros(N, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for j in range(k):
            _pivot(M, j, rows, x)
            d = M[:, j, j]
            bad |= ~(d != 0)
            d = np.where(d != 0, d, dt.type(1))
            for i in range(j + 1, k):
                f = M[:, i, j] / d
                M[:, i, j:] = M[:, i, j:] - f[:, None] * M[:, j, j:]
                x[:, i] = x[:, i] - f * x[:, j]
        for j in range(k - 1, -1, -1):
            s = x[:, j]
            for i in range(j + 1, k):
                s = s - M[:, j, i] * x[:, i]
            x[:, j] = s / M[:, j, j]
    x[bad] = np.nan
    return x


def det(M: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """Determinants of (N, k, k) matrices the way ``numpy.linalg.det`` computes them, in
    the matrices' dtype, from elementwise operations only.

    LU with partial pivoting in the order of LAPACK's unblocked ``getf2`` (the first
    largest pivot, the column below it scaled by the pivot's reciprocal, a rank-one
    update), then numpy's own assembly: the permutation's sign times the signs of U's
    diagonal, times exp of the sum of log |u_ii| (numpy computes det through slogdet).
    BLAS kernels would order the update's sums differently per processor; here the
    order is fixed, so the result is the same on every machine.

    Parameters
    ----------
    M : ndarray, shape (N, k, k), float32 or float64

    Returns
    -------
    ndarray, shape (N,)
        In M's dtype; 0 where a pivot is exactly 0.
    """
    A = np.array(M, dtype=_working(M), copy=True)
    f = A.dtype.type
    N, k = A.shape[0], A.shape[1]
    rows = np.arange(N)
    sign = np.ones(N, dtype=A.dtype)
    logdet = np.zeros(N, dtype=A.dtype)
    zero = np.zeros(N, dtype=bool)
    tiny = f(np.finfo(A.dtype).tiny)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for j in range(k):
            sign = np.where(_pivot(A, j, rows), -sign, sign)
            d = A[:, j, j]
            nonzero = d != 0
            big = np.abs(d) >= tiny
            d_safe = np.where(nonzero, d, f(1))
            r = np.where(nonzero & big, f(1) / d_safe, f(0))
            for i in range(j + 1, k):
                col = A[:, i, j]
                # getf2 scales by the reciprocal unless the pivot is below the normal range.
                lij = np.where(big, col * r, np.where(nonzero, col / d_safe, col))
                A[:, i, j] = lij
                A[:, i, j + 1 :] = A[:, i, j + 1 :] - lij[:, None] * A[:, j, j + 1 :]
            zero |= ~nonzero
            sign = np.where(d < 0, -sign, sign)
            logdet = logdet + log_in(np.abs(d_safe))
    return np.where(zero, f(0), sign * exp_in(logdet))


def symmetric_eigen(a: npt.ArrayLike, sweeps: int = 16) -> tuple[FloatArray, FloatArray]:
    """Eigenvalues and eigenvectors of (…, k, k) symmetric matrices by cyclic Jacobi.

    Each rotation zeroes one off-diagonal pair (p, q), in the fixed order (0, 1), (0, 2),
    …, (k−2, k−1); a sweep leaves a pair alone once |a_pq| ≤ u·√|a_pp·a_qq| (or a_pq is
    0), the relative criterion under which Jacobi is accurate for positive definite
    matrices (Demmel & Veselić 1992). Like :func:`singular_values` it is made of
    elementwise operations only, so it rounds alike on every machine, where LAPACK's
    ``syevd`` follows the BLAS kernel. Only the upper triangle's mirror is used: the
    input is symmetrised as (A + Aᵀ)/2 first.

    Parameters
    ----------
    a : array-like, shape (..., k, k)
    sweeps : int
        At most this many rounds over the pairs (convergence is quadratic: 3×3 and 4×4
        matrices need four to six).

    Returns
    -------
    tuple of ndarray
        λ (..., k) ascending, and V (..., k, k) whose columns are the matching unit
        eigenvectors; float32 input is computed in float32. Non-finite matrices give
        non-finite eigenvalues.
    """
    m = np.array(a, dtype=_working(a), copy=True)
    f = m.dtype.type
    m = (m + np.swapaxes(m, -1, -2)) * f(0.5)
    u = f(np.finfo(m.dtype).eps / 2)
    shape = m.shape[:-2]
    k = m.shape[-1]
    v, pairs = _rotations(m)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for _ in range(sweeps):
            rotated = False
            for p, q in pairs:
                apq = m[..., p, q]
                app, aqq = m[..., p, p], m[..., q, q]
                act = (apq != 0) & ~(np.abs(apq) <= u * np.sqrt(np.abs(app * aqq)))
                act &= np.isfinite(apq)
                if not act.any():
                    continue
                rotated = True
                g = np.where(act, apq, f(1))
                theta = (aqq - app) / (f(2) * g)
                sign = np.where(theta >= 0, f(1), f(-1))
                # Past 1/√u, t = 1/(2θ) to working accuracy, and θ² could overflow.
                big = ~(np.abs(theta) <= f(1) / np.sqrt(u))
                t = np.where(
                    big,
                    f(0.5) / np.where(theta != 0, theta, f(1)),
                    sign / (np.abs(theta) + np.sqrt(f(1) + theta * theta)),
                )
                t = np.where(act & np.isfinite(t), t, f(0))
                c = f(1) / np.sqrt(f(1) + t * t)
                s = t * c
                # A ← JᵀAJ: columns p, q, then rows p, q; then the exact zero and the
                # diagonal as the rotation defines them (app − t·apq, aqq + t·apq).
                mp, mq = m[..., :, p].copy(), m[..., :, q].copy()
                m[..., :, p] = c[..., None] * mp - s[..., None] * mq
                m[..., :, q] = s[..., None] * mp + c[..., None] * mq
                rp, rq = m[..., p, :].copy(), m[..., q, :].copy()
                m[..., p, :] = c[..., None] * rp - s[..., None] * rq
                m[..., q, :] = s[..., None] * rp + c[..., None] * rq
                new_p, new_q = app - t * apq, aqq + t * apq
                m[..., p, p] = np.where(act, new_p, m[..., p, p])
                m[..., q, q] = np.where(act, new_q, m[..., q, q])
                m[..., p, q] = np.where(act, f(0), m[..., p, q])
                m[..., q, p] = np.where(act, f(0), m[..., q, p])
                vp, vq = v[..., :, p].copy(), v[..., :, q].copy()
                v[..., :, p] = c[..., None] * vp - s[..., None] * vq
                v[..., :, q] = s[..., None] * vp + c[..., None] * vq
            if not rotated:
                break
    lam = np.diagonal(m, axis1=-2, axis2=-1).copy()
    bad = ~np.isfinite(m.reshape(*shape, k * k)).all(axis=-1)
    lam[bad] = np.nan
    order = np.argsort(lam, axis=-1, kind="stable")
    lam = np.take_along_axis(lam, order, axis=-1)
    v = np.take_along_axis(v, order[..., None, :], axis=-1)
    return lam, v


def lstsq(A: npt.ArrayLike, b: npt.ArrayLike, rank_tol: float) -> tuple[FloatArray, Any]:
    """Least-squares solutions of a batch A x ≈ b by one-sided Jacobi's SVD.

    With A·V = [σ₁u₁ … σ_k u_k] from the rotations, x = Σⱼ vⱼ ((A vⱼ)·b)/σⱼ²: what
    ``numpy.linalg.lstsq`` computes, in elementwise operations only.

    Parameters
    ----------
    A : array-like, shape (N, m, k)
    b : array-like, shape (N, m)
    rank_tol : float
        A row is rank-deficient where its smallest σ ≤ rank_tol · its largest.

    Returns
    -------
    x : ndarray, shape (N, k)
        float32 when both inputs are float32 (NaN rows where A or b is not finite).
    deficient : ndarray of bool, shape (N,)
    """
    dt = np.result_type(_working(A), _working(b))
    M = np.asarray(A, dtype=dt)
    rhs = np.asarray(b, dtype=dt)
    bad = ~np.isfinite(M).all(axis=(1, 2)) | ~np.isfinite(rhs).all(axis=1)
    M = np.where(bad[:, None, None], dt.type(0), M)
    av, v = _one_sided(M, 16)
    sigma = norm(av, axis=-2)
    with np.errstate(divide="ignore", invalid="ignore"):
        coef = total(av * rhs[:, :, None], axis=1) / (sigma * sigma)
        x = matvec(v, coef)
    top = sigma.max(axis=1)
    deficient = (sigma.min(axis=1) <= dt.type(rank_tol) * top) | bad
    x[bad] = np.nan
    return x, deficient
