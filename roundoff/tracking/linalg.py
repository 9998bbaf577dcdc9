"""Small dense matrices over a batch of tracks, elementwise: no BLAS, the same bits on
every machine, and float32 kept float32.

Every product is a left-to-right sum of elementwise products
(:func:`roundoff.core.portable.total`), every factorization a loop over the (≤ 13)
columns with the batch in the vectorised axis. The factorizations are the textbook
ones the filter forms need: Householder triangularization and Givens rotations (the
square-root array form's time and measurement updates), the U D Uᵀ decomposition and
the modified weighted Gram–Schmidt of Thornton's time update (Bierman 1977, ch. V–VI;
Grewal & Andrews, "Kalman Filtering", ch. 6).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable

Array = npt.NDArray[np.floating[Any]]


def mm(a: Array, b: Array) -> Array:
    """a @ b for batches (N, i, k) × (N, k, j), each entry a left-to-right sum.

    Parameters
    ----------
    a : ndarray, shape (N, i, k)
    b : ndarray, shape (N, k, j) or (k, j)

    Returns
    -------
    ndarray, shape (N, i, j)
    """
    return portable.total(a[..., :, :, None] * b[..., None, :, :], axis=-2)


def mv(a: Array, x: Array) -> Array:
    """a @ x for batches (N, i, k) × (N, k).

    Parameters
    ----------
    a : ndarray, shape (N, i, k) or (i, k)
    x : ndarray, shape (N, k)

    Returns
    -------
    ndarray, shape (N, i)
    """
    return portable.total(a * x[..., None, :], axis=-1)


def transpose(a: Array) -> Array:
    """The batch of transposes.

    Parameters
    ----------
    a : ndarray, shape (..., i, j)

    Returns
    -------
    ndarray, shape (..., j, i)
        A view.
    """
    return np.swapaxes(a, -1, -2)


def triangularize(a: Array) -> Array:
    """Lower-triangular L (N, m, m), positive diagonal, with L Lᵀ = A Aᵀ for A (N, m, k),
    k ≥ m: Householder reflections from the right (a QR factorization of Aᵀ).

    Parameters
    ----------
    a : ndarray, shape (N, m, k)

    Returns
    -------
    ndarray, shape (N, m, m)
        In a's dtype; a zero column of the reflections gives a zero diagonal entry.
    """
    M = np.array(a, copy=True)
    m = M.shape[1]
    one = M.dtype.type(1)
    with np.errstate(all="ignore"):
        for j in range(m):
            x = M[:, j, j:]
            # The sum of squares past the pivot first, shared by the norm and by v·v, and
            # the pivot's term of M v last: only the last operations wait for the
            # reflection's square root (the compiled form's latency, kernels/kalman.py).
            tail = portable.total(x[:, 1:] * x[:, 1:], axis=-1)
            norm = np.sqrt(x[:, 0] * x[:, 0] + tail)
            sign = np.where(x[:, 0] < 0, -one, one)
            alpha = -sign * norm
            v = x.copy()
            v[:, 0] = x[:, 0] - alpha
            vv = v[:, 0] * v[:, 0] + tail
            safe = vv > 0
            scale = np.where(safe, (one + one) / np.where(safe, vv, one), 0)
            rows = M[:, j:, j:]
            w = portable.total(rows[:, :, 1:] * v[:, None, 1:], axis=-1)
            w = w + rows[:, :, 0] * v[:, None, 0]
            M[:, j:, j:] = rows - (scale[:, None] * w)[:, :, None] * v[:, None, :]
    L = M[:, :, :m]
    L = np.tril(L)
    flip = np.where(np.diagonal(L, axis1=1, axis2=2) < 0, -one, one)
    return L * flip[:, None, :]


def givens_update(S: Array, f: Array, root_r: Array) -> tuple[Array, Array, Array]:
    """The square-root array update of one scalar measurement by Givens rotations:
    the pre-array [[√r, f], [0, S]] (f = h S) taken to [[√s, 0], [g, S⁺]], lower S⁺
    with a positive diagonal, s = r + f fᵀ, the gain K = g / √s and S⁺ S⁺ᵀ = S Sᵀ − K s Kᵀ.

    The entries of f are rotated into the first column from the last to the first;
    column j then gains entries only in rows ≥ j, so S⁺ stays lower triangular at
    O(m²) work (Kailath, Sayed & Hassibi 2000, ch. 12).

    Parameters
    ----------
    S : ndarray, shape (N, m, m)
        Lower triangular.
    f : ndarray, shape (N, m)
        h S.
    root_r : ndarray, shape (N,)
        √r.

    Returns
    -------
    root_s : ndarray, shape (N,)
        √s.
    g : ndarray, shape (N, m)
        K √s.
    S_new : ndarray, shape (N, m, m)
    """
    S = np.array(S, copy=True)
    N, m, _ = S.shape
    one = S.dtype.type(1)
    g = np.zeros((N, m), dtype=S.dtype)
    a = np.array(root_r, dtype=S.dtype, copy=True)
    with np.errstate(all="ignore"):
        for j in range(m - 1, -1, -1):
            b = f[:, j]
            rho = np.sqrt(a * a + b * b)
            c = (a / rho)[:, None]
            s = (b / rho)[:, None]
            gj, Sj = g[:, j:].copy(), S[:, j:, j].copy()
            g[:, j:] = c * gj + s * Sj
            S[:, j:, j] = c * Sj - s * gj
            a = rho
        flip = np.where(np.diagonal(S, axis1=1, axis2=2) < 0, -one, one)
    return a, g, S * flip[:, None, :]


def cholesky(a: Array) -> tuple[Array, npt.NDArray[np.bool_]]:
    """Lower-triangular L with L Lᵀ = A for symmetric A (N, m, m) (its lower triangle read),
    and where A is positive definite (every pivot > 0 and finite).

    Parameters
    ----------
    a : ndarray, shape (N, m, m)

    Returns
    -------
    L : ndarray, shape (N, m, m)
        NaN rows from the first failed pivot on.
    ok : ndarray of bool, shape (N,)
    """
    N, m, _ = a.shape
    L = np.zeros_like(a)
    ok = np.ones(N, dtype=bool)
    with np.errstate(all="ignore"):
        for j in range(m):
            s = a[:, j, j] - portable.total(L[:, j, :j] * L[:, j, :j], axis=-1)
            ok &= s > 0
            d = np.sqrt(np.where(s > 0, s, np.nan))
            L[:, j, j] = d
            for i in range(j + 1, m):
                t = a[:, i, j] - portable.total(L[:, i, :j] * L[:, j, :j], axis=-1)
                L[:, i, j] = t / d
    return L, ok


def positive_definite(a: Array) -> npt.NDArray[np.bool_]:
    """Whether each symmetric A (N, m, m) is positive definite: its Cholesky factorization
    in A's own dtype runs to the end (the test an embedded filter would make).

    Parameters
    ----------
    a : ndarray, shape (N, m, m)

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    return cholesky(a)[1]


def ud_decompose(a: Array) -> tuple[Array, Array]:
    """U (unit upper-triangular) and D (diagonal, as a vector) with A = U diag(D) Uᵀ.

    Parameters
    ----------
    a : ndarray, shape (N, m, m)
        Symmetric positive semidefinite (its upper triangle read).

    Returns
    -------
    U : ndarray, shape (N, m, m)
    D : ndarray, shape (N, m)
        A zero pivot leaves its column of U zero above the diagonal.
    """
    m = a.shape[1]
    U = np.zeros_like(a)
    D = np.zeros(a.shape[:2], dtype=a.dtype)
    with np.errstate(all="ignore"):
        for j in range(m - 1, -1, -1):
            later = slice(j + 1, m)
            D[:, j] = a[:, j, j] - portable.total(D[:, later] * U[:, j, later] ** 2, axis=-1)
            U[:, j, j] = 1
            dj = np.where(D[:, j] != 0, D[:, j], 1)
            for i in range(j):
                t = a[:, i, j] - portable.total(
                    D[:, later] * U[:, i, later] * U[:, j, later], axis=-1
                )
                U[:, i, j] = np.where(D[:, j] != 0, t / dj, 0)
    return U, D


def thornton(W: Array, Dw: Array) -> tuple[Array, Array]:
    """U D Uᵀ = W diag(Dw) Wᵀ by the modified weighted Gram–Schmidt (Thornton's time
    update, W = [F U, G], Dw = [D, D_q]).

    Parameters
    ----------
    W : ndarray, shape (N, m, k)
    Dw : ndarray, shape (N, k)
        Non-negative weights.

    Returns
    -------
    U : ndarray, shape (N, m, m)
    D : ndarray, shape (N, m)
        D ≤ 0 (or NaN) where the result is not positive definite.
    """
    W = np.array(W, copy=True)
    N, m, _ = W.shape
    U = np.zeros((N, m, m), dtype=W.dtype)
    D = np.zeros((N, m), dtype=W.dtype)
    with np.errstate(all="ignore"):
        for k in range(m - 1, -1, -1):
            c = W[:, k, :] * Dw
            D[:, k] = portable.total(W[:, k, :] * c, axis=-1)
            dk = np.where(D[:, k] > 0, D[:, k], np.nan)
            d = c / dk[:, None]
            U[:, k, k] = 1
            for j in range(k):
                u = portable.total(W[:, j, :] * d, axis=-1)
                U[:, j, k] = u
                W[:, j, :] = W[:, j, :] - u[:, None] * W[:, k, :]
    return U, D


def ud_product(U: Array, D: Array) -> npt.NDArray[np.float64]:
    """U diag(D) Uᵀ in float64 (to read a factored covariance without rounding it again
    in the factors' dtype).

    Parameters
    ----------
    U : ndarray, shape (..., m, m)
    D : ndarray, shape (..., m)

    Returns
    -------
    ndarray, shape (..., m, m), float64
    """
    U64, D64 = U.astype(np.float64), D.astype(np.float64)
    return np.asarray(mm(U64 * D64[..., None, :], transpose(U64)), dtype=np.float64)
