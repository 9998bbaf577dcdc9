"""Sums, dot products, norms, matrix-vector products, a small linear solve and singular
values in a fixed order of elementwise operations (no BLAS, no LAPACK)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.portable.elementary import exp_in, log_in

FloatArray = npt.NDArray[np.float64]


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
    u = np.array(a, dtype=_working(a), copy=True)
    f = u.dtype.type
    converged = f(np.finfo(u.dtype).eps / 2)
    shape = u.shape[:-2]
    k = u.shape[-1]
    v = np.broadcast_to(np.eye(k, dtype=u.dtype), (*shape, k, k)).copy()
    pairs = [(p, q) for p in range(k) for q in range(p + 1, k)]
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
