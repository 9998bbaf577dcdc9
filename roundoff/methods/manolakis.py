"""``manolakis``: the matrix form (13) — constants from the stations, then one
mat-vec and one quadratic form per range triple (DESIGN §4.1).

With s = (r1², r2², r3²):  p4 = A s + b ± sqrt(sᵀ Q s + gᵀ s + c) n̂, where
A = V G⁻¹ E, b = p1 + V G⁻¹ e0, Q = -Eᵀ G⁻¹ E, g = (1, 0, 0) - 2 Eᵀ G⁻¹ e0,
c = -e0ᵀ G⁻¹ e0, n̂ = (v1 × v2)/|v1 × v2|, G the Gram matrix of (v1, v2) and
G⁻¹ = adj(G)/det G (D. E. Manolakis, "Efficient solution and performance
analysis of 3-D position estimation by trilateration", IEEE Trans. AES 32(4),
1996; Thomas & Ros 2005, eq. 13).

For tracking, :func:`precompute` once and call ``solve`` for every new triple.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.dtypes import float_dtype
from roundoff.inputs import prepare
from roundoff.methods._common import cross, dot, nonfinite, split
from roundoff.methods._registry import FloatArray, MethodOutput, register
from roundoff.solution import Solution, finish
from roundoff.status import Status, new_status

NAME = "manolakis"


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
        """Both branches for ranges (..., 3), broadcast against the stations' batch.

        With one station triple (batch shape ()), ranges (N, 3) gives N fixes.
        """
        nb = int(np.prod(self.batch_shape, dtype=np.int64))
        # Reuse the shared input checks with a dummy station triple per range row.
        probe = prepare(np.zeros((3, 3)), ranges, self.dtype)
        shape = np.broadcast_shapes(self.batch_shape, probe.batch_shape)
        idx = np.broadcast_to(np.arange(nb).reshape(self.batch_shape), shape).ravel()
        rows = np.broadcast_to(
            np.arange(probe.ranges.shape[0]).reshape(probe.batch_shape), shape
        ).ravel()
        r = probe.ranges[rows].astype(self.compute_dtype)
        out = _solve_flat(self, idx, r)
        prior = self.status[idx] | probe.status[rows]
        return finish(out, prior, self.dtype, tuple(shape), NAME, self.compute_dtype)


def _constants(stations: FloatArray) -> tuple[FloatArray, ...]:
    p1, p2, p3 = split(stations)
    v1 = p2 - p1
    v2 = p3 - p1
    s12 = dot(v1, v1)
    s13 = dot(v2, v2)
    gg = dot(v1, v2)
    det = s12 * s13 - gg * gg
    # G⁻¹ = adj(G) / det G, then M = V G⁻¹ (3×2) column by column.
    Gi = np.empty((stations.shape[0], 2, 2), dtype=stations.dtype)
    Gi[:, 0, 0] = s13 / det
    Gi[:, 0, 1] = -gg / det
    Gi[:, 1, 0] = -gg / det
    Gi[:, 1, 1] = s12 / det
    V = np.stack([v1, v2], axis=2)  # (M, 3, 2)
    M = np.einsum("nik,nkj->nij", V, Gi)
    E = np.array([[0.5, -0.5, 0.0], [0.5, 0.0, -0.5]], dtype=stations.dtype)
    e0 = np.stack([s12, s13], axis=1) * 0.5
    A = np.einsum("nik,kj->nij", M, E)
    b = p1 + np.einsum("nik,nk->ni", M, e0)
    Q = -np.einsum("ki,nkl,lj->nij", E, Gi, E)
    unit = np.zeros(3, dtype=stations.dtype)
    unit[0] = 1
    g = unit - np.einsum("ki,nkl,nl->ni", E, Gi, e0) * 2
    c = -np.einsum("nk,nkl,nl->n", e0, Gi, e0)
    n = cross(v1, v2)
    n_hat = n / np.sqrt(dot(n, n))[:, None]
    return A, b, Q, g, c, n_hat, det


def _precompute_flat(
    stations: FloatArray, prior: npt.NDArray[np.uint8]
) -> tuple[tuple[FloatArray, ...], npt.NDArray[np.uint8]]:
    with np.errstate(all="ignore"):
        A, b, Q, g, c, n_hat, det = _constants(stations)
    status = new_status(det.shape)
    overflow = nonfinite(det, A.reshape(-1, 9), b, Q.reshape(-1, 9), g, c, n_hat) & (det > 0)
    status[overflow] |= int(Status.OVERFLOW)
    status[~(det > 0) & ~overflow] |= int(Status.DEGENERATE_STATIONS)
    return (A, b, Q, g, c, n_hat), status | prior


def precompute(
    stations: Any, *, dtype: Any = "float64", compute_dtype: Any | None = None
) -> ManolakisConstants:
    """Manolakis' constants for stations (..., 3, 3), rounded to ``dtype``."""
    dt = float_dtype(dtype, argument="dtype")
    cdt = dt if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    batch = prepare(stations, np.zeros(3), dt)
    consts, status = _precompute_flat(batch.stations.astype(cdt), batch.status)
    return ManolakisConstants(*consts, status, batch.batch_shape, dt, cdt)


def _solve_flat(k: ManolakisConstants, idx: npt.NDArray[np.intp], ranges: FloatArray) -> MethodOutput:
    s = ranges * ranges
    with np.errstate(all="ignore"):
        if k.A.shape[0] == 1:
            # Fixed stations: plain matrix products, the tracking fast path.
            A, Q = k.A[0], k.Q[0]
            ps = s @ A.T + k.b[0]
            h2 = ((s @ Q) * s).sum(axis=1) + s @ k.g[0] + k.c[0]
            n_hat = k.n_hat[0]
            root = np.sqrt(np.maximum(h2, 0))
            lift = root[:, None] * n_hat
        else:
            A, Q = k.A[idx], k.Q[idx]
            ps = np.einsum("nij,nj->ni", A, s) + k.b[idx]
            h2 = np.einsum("ni,nij,nj->n", s, Q, s) + np.einsum("ni,ni->n", k.g[idx], s) + k.c[idx]
            root = np.sqrt(np.maximum(h2, 0))
            lift = root[:, None] * k.n_hat[idx]
    status = new_status(h2.shape)
    status[h2 < 0] |= int(Status.NO_REAL_SOLUTION)
    status[~np.isfinite(h2)] |= int(Status.OVERFLOW)
    return MethodOutput(ps + lift, ps - lift, status)


@register(NAME, "Manolakis' matrix form (13): precomputed constants, mat-vec + quadratic form")
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches for stations (N, 3, 3) and ranges (N, 3), in their dtype."""
    n = stations.shape[0]
    consts, status = _precompute_flat(stations, new_status((n,)))
    dt = stations.dtype
    k = ManolakisConstants(*consts, status, (n,), dt, dt)
    out = _solve_flat(k, np.arange(n), ranges)
    return MethodOutput(out.upper, out.lower, out.status | status)
