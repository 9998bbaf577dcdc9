"""The smallest eigenvalue of the iteration matrix, for the stop rule of
:mod:`roundoff.multi.iterative`: cyclic Jacobi on 3×3 symmetric matrices, compiled
(:mod:`roundoff.kernels.eigen3`) once ready, in numpy until then (the same bits)."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core import portable
from roundoff.core.background import COMPILES
from roundoff.core.contract import FloatArray
from roundoff.multi._common import register_twins

#: Jacobi sweeps at most for the 3×3 eigenvalues (quadratic convergence: 3×3 needs 4–6).
EIGEN_SWEEPS = 12


def lowest_eigenvalue(H: FloatArray) -> FloatArray:
    """λ_min of symmetric 3×3 matrices (N, 3, 3) by cyclic Jacobi on their six entries.

    The eigenvalues-only form of :func:`roundoff.core.portable.symmetric_eigen`, for the
    iteration's hot loop: IEEE operations in a fixed order, so it rounds alike on every
    machine, where LAPACK's ``syevd`` follows the BLAS kernel. Compiled
    (:mod:`roundoff.kernels.eigen3`, the same operations: the same bits) once that kernel
    is ready; until then, and without numba, in numpy.

    Parameters
    ----------
    H : ndarray, shape (N, 3, 3)
        float32 or float64.

    Returns
    -------
    ndarray, shape (N,)
        In H's dtype; NaN where H is not finite.
    """
    try:
        from roundoff.kernels import eigen3
    except ImportError:  # no numba
        return lowest_eigenvalue_numpy(H)
    if _eigen_kernel_ready(H.dtype):
        return eigen3.lowest_eigenvalue(H, EIGEN_SWEEPS)
    return lowest_eigenvalue_numpy(H)


def _eigen_kernel_ready(dtype: np.dtype[Any], wait: bool = False) -> bool:
    from roundoff.kernels import eigen3

    tiny = np.eye(3, dtype=dtype)[None]
    prepare = lambda: eigen3.lowest_eigenvalue(tiny, EIGEN_SWEEPS)  # noqa: E731
    return COMPILES.ready(("eigen3", dtype.name), prepare, wait)


def compile_kernels() -> None:
    """Compile (or load from the cache) the multi-station solvers' kernels (the stop rule's
    λ_min, the twins of portable.solve and one-sided Jacobi, and ``compensated_newton``'s),
    float32 and float64, now."""
    try:
        import roundoff.kernels.eigen3  # noqa: F401
    except ImportError:  # no numba: the numpy forms are used
        return
    for dt in (np.float32, np.float64):
        _eigen_kernel_ready(np.dtype(dt), wait=True)
    register_twins()
    portable.linear.prepare_compiled()
    from roundoff.multi.compensated import compile_kernels as compile_compensated

    compile_compensated()


def lowest_eigenvalue_numpy(H: FloatArray) -> FloatArray:
    """:func:`lowest_eigenvalue` in numpy, a rotation at a time over the whole batch.

    Parameters
    ----------
    H : ndarray, shape (N, 3, 3)

    Returns
    -------
    ndarray, shape (N,)
    """
    f = H.dtype.type
    u = f(np.finfo(H.dtype).eps / 2)
    limit = f(1) / np.sqrt(u)
    m = {(i, j): H[:, i, j] * f(0.5) + H[:, j, i] * f(0.5) for i in range(3) for j in range(i, 3)}
    with np.errstate(all="ignore"):
        for _ in range(EIGEN_SWEEPS):
            rotated = False
            for p, q, r in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
                apq, app, aqq = m[p, q], m[p, p], m[q, q]
                act = (apq != 0) & ~(np.abs(apq) <= u * np.sqrt(np.abs(app * aqq)))
                act &= np.isfinite(apq)
                if not act.any():
                    continue
                rotated = True
                theta = (aqq - app) / (f(2) * np.where(act, apq, f(1)))
                sign = np.where(theta >= 0, f(1), f(-1))
                t = np.where(
                    np.abs(theta) <= limit,
                    sign / (np.abs(theta) + np.sqrt(f(1) + theta * theta)),
                    f(0.5) / np.where(theta != 0, theta, f(1)),
                )
                t = np.where(act & np.isfinite(t), t, f(0))
                c = f(1) / np.sqrt(f(1) + t * t)
                s = t * c
                # The rotation in the (p, q) plane: a_pq → 0, the diagonal moves by t·a_pq,
                # and the two entries coupling p and q to the third index r rotate.
                pr, qr = (min(p, r), max(p, r)), (min(q, r), max(q, r))
                apr, aqr = m[pr], m[qr]
                m[p, p] = app - t * apq
                m[q, q] = aqq + t * apq
                m[p, q] = np.where(act, f(0), apq)
                m[pr] = c * apr - s * aqr
                m[qr] = s * apr + c * aqr
            if not rotated:
                break
        low = np.minimum(np.minimum(m[0, 0], m[1, 1]), m[2, 2])
    finite = np.isfinite(H.reshape(H.shape[0], 9)).all(axis=1)
    return np.where(finite, low, f(np.nan))
