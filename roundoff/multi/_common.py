"""What several multi-station solvers share: centring, the stations' rank, the plane."""

from __future__ import annotations

import functools
import hashlib
import threading
from collections import OrderedDict
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.core.contract import FloatArray
from roundoff.core.status import Status


@functools.cache
def register_twins() -> None:
    """Let portable.solve and one-sided Jacobi use their compiled twins (the same bits),
    at the first multi-station solve: importing roundoff must not import numba."""
    try:
        import roundoff.kernels.small_linear  # noqa: F401
    except ImportError:  # no numba: the numpy forms
        pass


COPLANAR = int(Status.COPLANAR_STATIONS)
DEGENERATE = int(Status.DEGENERATE_STATIONS)


def centred(stations: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The stations' centroid (N, 3) and the stations relative to it (N, n, 3)."""
    c = stations.mean(axis=1)
    return c, stations - c[:, None, :]


def shape_flags(a: FloatArray) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], FloatArray]:
    """Coplanar and collinear stations as the compute dtype sees them, and the normal.

    Parameters
    ----------
    a : ndarray, shape (N, n, 3)
        Centred stations.

    Returns
    -------
    coplanar, collinear : ndarray of bool, shape (N,)
        The smallest (second smallest) singular value of the centred stations within
        n·u of the largest: no direction out of their plane (line) is resolved.
    normal : ndarray, shape (N, 3)
        The unit normal of the best-fit plane.
    """
    key = (a.dtype.str, a.shape, hashlib.blake2b(np.ascontiguousarray(a).tobytes()).digest())
    with _SHAPES_LOCK:
        known = _SHAPES.get(key)
        if known is not None:
            _SHAPES.move_to_end(key)
    if known is None:
        known = _shape_flags(a)
        with _SHAPES_LOCK:
            _SHAPES[key] = known
            while len(_SHAPES) > _SHAPES_KEPT:
                _SHAPES.popitem(last=False)
    return known[0].copy(), known[1].copy(), known[2].copy()


#: The last few batches' shapes: every solver of a block asks for the same stations'.
_SHAPES: OrderedDict[Any, tuple[Any, Any, Any]] = OrderedDict()
_SHAPES_KEPT = 8
_SHAPES_LOCK = threading.Lock()


def _shape_flags(a: FloatArray) -> tuple[Any, Any, Any]:
    n = a.shape[1]
    a, bad = sanitized(a)
    # One-sided Jacobi in a's dtype (LAPACK's SVD would round by the machine's kernels).
    s, v = portable.singular_values(a)
    tol = np.asarray(n * np.finfo(a.dtype).eps, dtype=a.dtype) * s[:, 0]
    return (s[:, 2] <= tol) | bad, (s[:, 1] <= tol) | bad, v[:, :, 2]


def orient(
    upper: FloatArray, lower: FloatArray, stations: FloatArray, normal: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Order a mirror pair: upper on the side the stations' normal ν points to.

    Parameters
    ----------
    upper, lower : ndarray, shape (N, 3)
    stations : ndarray, shape (N, n, 3)
    normal : ndarray, shape (N, 3)
        Any normal of the plane (its sign is fixed here).

    Returns
    -------
    upper, lower : ndarray, shape (N, 3)
    """
    # The first i with aᵢ ≠ a₁, then the first j > i with a non-zero cross product: the
    # exact truth's rule (roundoff.truth.intmat.plane_normal).
    rel = stations - stations[:, :1, :]
    N, n = stations.shape[0], stations.shape[1]
    rows = np.arange(N)
    moved = (rel != 0).any(axis=2)
    moved[:, 0] = False
    i = np.argmax(moved, axis=1)  # 0 where no station differs from the first
    ri = rel[rows, i]
    cand = np.cross(ri[:, None, :], rel)  # (N, n, 3); row j is rel_i × rel_j
    later = np.arange(n)[None, :] > i[:, None]
    usable = later & (cand != 0).any(axis=2) & (i > 0)[:, None]
    j = np.argmax(usable, axis=1)
    nu = np.where(usable[rows, j][:, None], cand[rows, j], 0).astype(normal.dtype)
    sign = np.sign((normal * nu).sum(axis=1))
    side = ((upper - lower) * normal).sum(axis=1) * sign
    swap = (side < 0)[:, None]
    return np.where(swap, lower, upper), np.where(swap, upper, lower)


def sanitized(M: FloatArray) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """A batch of matrices with non-finite ones replaced, for LAPACK calls that would
    otherwise fail the whole batch (an SVD of a NaN matrix does not converge).

    Parameters
    ----------
    M : ndarray, shape (N, ..., k, k) or (N, m, k)

    Returns
    -------
    M : ndarray
        The same, rows with a NaN or inf anywhere set to an identity-like matrix.
    bad : ndarray of bool, shape (N,)
        Those rows: their results must be discarded.
    """
    bad = np.asarray(~np.isfinite(M.reshape(M.shape[0], -1)).all(axis=1), dtype=bool)
    if bad.any():
        M = M.copy()
        M[bad] = np.eye(M.shape[-2], M.shape[-1], dtype=M.dtype)
    return M, bad
