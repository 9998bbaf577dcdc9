"""Manolakis' form (13) for tracking: constants once per station triple, then
one mat-vec and one quadratic form per new range triple.

This is the user-facing layer above the ``manolakis`` evaluation
(:mod:`roundoff.methods.manolakis`): it validates the inputs, keeps the
constants with their station statuses, and finishes every fix's status the way
:func:`roundoff.trilaterate` does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.core.dtypes import float_dtype
from roundoff.core.inputs import prepare, prepare_ranges
from roundoff.core.solution import Solution, finish
from roundoff.core.status import Status
from roundoff.kernels.signs import exactly_degenerate
from roundoff.methods import manolakis


@dataclass(frozen=True)
class ManolakisConstants:
    """Precomputed constants for a batch of M station triples, in ``dtype``.

    A: (M, 3, 3), b: (M, 3), Q: (M, 3, 3), g: (M, 3), c: (M,), n_hat: (M, 3);
    status: (M,) flags decided from the stations alone (DEGENERATE_STATIONS,
    OVERFLOW, INVALID_INPUT); ``batch_shape`` the stations' batch shape.
    """

    A: FloatArray
    b: FloatArray
    Q: FloatArray
    g: FloatArray
    c: FloatArray
    n_hat: FloatArray
    status: npt.NDArray[np.uint8]
    batch_shape: tuple[int, ...]
    dtype: np.dtype[np.floating[Any]]
    compute_dtype: np.dtype[np.floating[Any]]

    def solve(self, ranges: Any) -> Solution:
        """Both branches for new range triples with the kept constants.

        Parameters
        ----------
        ranges : array-like, shape (..., 3)
            Broadcast against the stations' batch; with one station triple (batch
            shape ()), ranges (N, 3) gives N fixes.

        Returns
        -------
        Solution
            As :func:`roundoff.trilaterate` returns it, method "manolakis".
        """
        rg, rstatus, rshape = prepare_ranges(ranges, self.dtype)
        r = rg.astype(self.compute_dtype, copy=False)
        if self.batch_shape == ():
            # One station triple: every fix uses the same constants.
            out = _solve_tracking(self, r)
            return finish(out, rstatus, self.dtype, rshape, manolakis.NAME, self.compute_dtype)
        try:
            shape = np.broadcast_shapes(self.batch_shape, rshape)
        except ValueError as exc:
            raise ValueError(
                f"batch shapes of the stations {self.batch_shape} and ranges {rshape} "
                "do not broadcast"
            ) from exc
        nb = int(np.prod(self.batch_shape, dtype=np.int64))
        idx = np.broadcast_to(np.arange(nb).reshape(self.batch_shape), shape).ravel()
        rows = np.broadcast_to(np.arange(rg.shape[0]).reshape(rshape), shape).ravel()
        out = _solve_flat(self, idx, r[rows])
        return finish(
            out, rstatus[rows], self.dtype, tuple(shape), manolakis.NAME, self.compute_dtype
        )


def precompute(
    stations: Any, *, dtype: Any = "float64", compute_dtype: Any | None = None
) -> ManolakisConstants:
    """Manolakis' constants of form (13) for station triples, kept for tracking.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
        Rows p1, p2, p3.
    dtype : float32 or float64
        The data dtype the stations are rounded to.
    compute_dtype : float32 or float64, optional
        The dtype of the constants (default ``dtype``).

    Returns
    -------
    ManolakisConstants
        A, b, Q, g, c, n̂ and the stations' own flags (DEGENERATE_STATIONS,
        OVERFLOW, INVALID_INPUT); call ``.solve(ranges)`` for fixes.
    """
    dt = float_dtype(dtype, argument="dtype")
    cdt = dt if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    batch = prepare(stations, np.zeros(3), dt)
    prior = batch.status.copy()
    prior[(prior == 0) & exactly_degenerate(batch.stations)] = int(Status.DEGENERATE_STATIONS)
    with np.errstate(all="ignore"):
        k = manolakis.constants(batch.stations.astype(cdt))
    status = manolakis.station_status(k, prior)
    A, b, Q, g, c, n_hat = manolakis.stack(k)
    return ManolakisConstants(A, b, Q, g, c, n_hat, status, batch.batch_shape, dt, cdt)


def _solve_tracking(k: ManolakisConstants, ranges: FloatArray) -> MethodOutput:
    """Fixes for ranges (N, 3) with the constants of one station triple, compiled
    (bit for bit :func:`_solve_fixed`, the numpy form)."""
    from roundoff.methods.registry import load_kernel

    load_kernel("manolakis")  # numba, or a clear message without it
    from roundoff.methods.compiled.manolakis import solve_tracking

    return solve_tracking(
        k.A[0], k.b[0], k.Q[0], k.g[0], k.c[0], k.n_hat[0], int(k.status[0]), ranges
    )


def _solve_fixed(k: ManolakisConstants, ranges: FloatArray) -> MethodOutput:
    """Fixes for ranges (N, 3) with the constants of one station triple (tracking), numpy."""
    n = ranges.shape[0]
    upper = np.empty_like(ranges)
    lower = np.empty_like(ranges)
    h2 = np.empty(n, dtype=ranges.dtype)
    A, Q, g, b, n_hat, c = k.A[0], k.Q[0], k.g[0], k.b[0], k.n_hat[0], k.c[0]
    with np.errstate(all="ignore"):
        # Cache-sized chunks, entry by entry over contiguous columns.
        for start in range(0, n, _CHUNK):
            sl = slice(start, start + _CHUNK)
            r = ranges[sl].T.copy()
            s = r * r
            Qs = [Q[i, 0] * s[0] + Q[i, 1] * s[1] + Q[i, 2] * s[2] for i in range(3)]
            q = (
                (s[0] * Qs[0] + s[1] * Qs[1] + s[2] * Qs[2])
                + (g[0] * s[0] + g[1] * s[1] + g[2] * s[2])
                + c
            )
            h2[sl] = q
            root = np.sqrt(np.maximum(q, 0))
            for i in range(3):
                p = A[i, 0] * s[0] + A[i, 1] * s[1] + A[i, 2] * s[2] + b[i]
                lift = root * n_hat[i]
                upper[sl, i] = p + lift
                lower[sl, i] = p - lift
    status = k.status[:1].repeat(n)
    fine = status == 0
    status[fine & (h2 < 0)] |= int(Status.NO_REAL_SOLUTION)
    bad = ~(np.isfinite(h2) & np.isfinite(upper).all(axis=1))
    status[fine & bad] |= int(Status.OVERFLOW)
    return MethodOutput(upper, lower, status)


#: Fixes per chunk in the tracking path (intermediates stay in cache).
_CHUNK = 1 << 13


def _solve_flat(
    k: ManolakisConstants, idx: npt.NDArray[np.intp], ranges: FloatArray
) -> MethodOutput:
    """Fixes for ranges (N, 3) with constants k[idx]; (N, 3) branches."""
    s = ranges * ranges
    with np.errstate(all="ignore"):
        A, Q = k.A[idx], k.Q[idx]
        # Fixed-order sums (einsum's kernels are SIMD-specific): the same bits anywhere.
        ps = portable.matvec(A, s) + k.b[idx]
        h2 = portable.dot(s, portable.matvec(Q, s)) + portable.dot(k.g[idx], s)
        h2 = h2 + k.c[idx]
        lift = np.sqrt(np.maximum(h2, 0))[:, None] * k.n_hat[idx]
    return manolakis.finish_solve(ps, lift, h2, k.status[idx])
