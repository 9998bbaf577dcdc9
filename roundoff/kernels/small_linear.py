"""Compiled twins of two routines of :mod:`roundoff.core.portable.linear`: the batched
Gaussian elimination (``solve``) and one-sided Jacobi's rotations (``_one_sided``).

Each performs the numpy form's IEEE operations in the numpy form's order, one matrix at a
time (no fused multiply-add: ``fastmath`` is off; sums left to right as ``total`` adds),
so the two give the same bits and a result never depends on whether the kernel had
compiled yet. Importing this module registers them (:func:`register_compiled`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core.portable import linear
from roundoff.kernels.jit import half_eps, kernel, like


@kernel
def _solve(M: Any, x: Any, bad: Any) -> None:
    N, k = x.shape
    one = like(M[0, 0, 0], 1.0)
    for c in range(N):
        for j in range(k):
            # The first largest |M[i, j]|, i ≥ j (a NaN counts as largest, as np.argmax).
            piv = j
            best = abs(M[c, j, j])
            if best == best:
                for r in range(j + 1, k):
                    v = abs(M[c, r, j])
                    if v != v:
                        piv = r
                        break
                    if v > best:
                        piv, best = r, v
            if piv != j:
                for col in range(k):
                    M[c, j, col], M[c, piv, col] = M[c, piv, col], M[c, j, col]
                x[c, j], x[c, piv] = x[c, piv], x[c, j]
            d = M[c, j, j]
            if not (d != 0):
                bad[c] = True
                d = one
            for i in range(j + 1, k):
                f = M[c, i, j] / d
                for col in range(j, k):
                    M[c, i, col] = M[c, i, col] - f * M[c, j, col]
                x[c, i] = x[c, i] - f * x[c, j]
        for j in range(k - 1, -1, -1):
            s = x[c, j]
            for i in range(j + 1, k):
                s = s - M[c, j, i] * x[c, i]
            x[c, j] = s / M[c, j, j]
        if bad[c]:
            for j in range(k):
                x[c, j] = np.nan


def solve(M: Any, x: Any) -> Any:
    """A x = b, elimination in place (see ``roundoff.core.portable.linear.solve``).

    Parameters
    ----------
    M : ndarray, shape (N, k, k)
        A copy of A (overwritten), float32 or float64, C-contiguous.
    x : ndarray, shape (N, k)
        A copy of b in M's dtype (overwritten by the solution).

    Returns
    -------
    ndarray, shape (N, k)
        ``x``: NaN rows where a pivot is exactly zero.
    """
    bad = np.zeros(x.shape[0], dtype=np.bool_)
    if x.shape[0]:
        _solve(M, x, bad)
    return x


@kernel
def _rotate(u: Any, v: Any, sweeps: int) -> None:
    N, m, k = u.shape
    f1 = like(u[0, 0, 0], 1.0)
    f0 = like(u[0, 0, 0], 0.0)
    f2 = like(u[0, 0, 0], 2.0)
    converged = half_eps(u[0, 0, 0])
    for c in range(N):
        for _ in range(sweeps):
            rotated = False
            for p in range(k):
                for q in range(p + 1, k):
                    alpha = u[c, 0, p] * u[c, 0, p]
                    beta = u[c, 0, q] * u[c, 0, q]
                    gamma = u[c, 0, p] * u[c, 0, q]
                    for r in range(1, m):
                        alpha = alpha + u[c, r, p] * u[c, r, p]
                        beta = beta + u[c, r, q] * u[c, r, q]
                        gamma = gamma + u[c, r, p] * u[c, r, q]
                    if not (abs(gamma) > converged * (np.sqrt(alpha) * np.sqrt(beta))):
                        continue
                    rotated = True
                    zeta = (beta - alpha) / (f2 * gamma)
                    sign = f1 if zeta >= 0 else -f1
                    t = sign / (abs(zeta) + np.sqrt(f1 + zeta * zeta))
                    if not np.isfinite(zeta):
                        t = f0
                    cs = f1 / np.sqrt(f1 + t * t)
                    sn = cs * t
                    for r in range(m):
                        up, uq = u[c, r, p], u[c, r, q]
                        u[c, r, p] = cs * up - sn * uq
                        u[c, r, q] = sn * up + cs * uq
                    for r in range(k):
                        vp, vq = v[c, r, p], v[c, r, q]
                        v[c, r, p] = cs * vp - sn * vq
                        v[c, r, q] = sn * vp + cs * vq
            if not rotated:
                break


def one_sided(u: Any, v: Any, sweeps: int) -> None:
    """One-sided Jacobi on u with the rotations accumulated in v, in place.

    Parameters
    ----------
    u : ndarray, shape (N, m, k)
        The matrices (overwritten by A·V), float32 or float64, C-contiguous.
    v : ndarray, shape (N, k, k)
        Identity matrices in u's dtype (overwritten by V).
    sweeps : int
        Rounds over the column pairs at most.
    """
    if u.shape[0]:
        _rotate(u, v, sweeps)


def _prepare_solve(dt: np.dtype[Any]) -> None:
    solve(np.eye(3, dtype=dt)[None].copy(), np.ones((1, 3), dtype=dt))


def _prepare_rotate(dt: np.dtype[Any]) -> None:
    one_sided(np.eye(3, dtype=dt)[None].copy(), np.eye(3, dtype=dt)[None].copy(), 2)


linear.register_compiled("solve", solve, _prepare_solve)
linear.register_compiled("one_sided", one_sided, _prepare_rotate)
