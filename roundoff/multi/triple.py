"""The best-conditioned triple of stations through the package's own trilateration.

Of the C(n, 3) triples, the one with the smallest geometric dilution of precision
at a first estimate p̂ (``linear_centred``, or ``eigen`` where that has no answer):
GDOP² = tr((UᵀU)⁻¹), U the unit vectors from the triple's stations to p̂ — the
error amplification of three ranges. That triple is solved by ``trilaterate``
with the ``compensated`` evaluation, and the branch with the smaller range residual
over all n stations is kept (both, as a mirror pair, where all stations are coplanar).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from roundoff.api import trilaterate
from roundoff.core import portable
from roundoff.core.contract import FloatArray
from roundoff.multi._common import COPLANAR, centred, orient, shape_flags
from roundoff.multi.eigen import solve_eigen
from roundoff.multi.linear import solve_linear_centred
from roundoff.multi.registry import MultiMethod, MultiOutput, register

#: The trilateration evaluation the triple goes through.
EVALUATION = "compensated"
#: Case × triple pairs whose GDOP is computed at once (about 40 MB of 3×3 matrices).
TRIPLES_PER_CHUNK = 1 << 18


def choose_triples(stations: FloatArray, estimate: FloatArray) -> np.ndarray:
    """Per case, the triple of station indices with the smallest GDOP at the estimate.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    estimate : ndarray, shape (N, 3)

    Returns
    -------
    ndarray of int64, shape (N, 3)
    """
    n = stations.shape[1]
    triples = np.array(list(combinations(range(n), 3)))
    # Cases a chunk at a time: every triple of every case at once is (N, C(n, 3), 3, 3)
    # twice over (5.4 GB for 10⁴ cases at n = 25); each case's choice is its own.
    rows = max(1, TRIPLES_PER_CHUNK // len(triples))
    if stations.shape[0] > rows:
        parts = range(0, stations.shape[0], rows)
        return np.concatenate(
            [choose_triples(stations[i : i + rows], estimate[i : i + rows]) for i in parts]
        )
    d = estimate[:, None, :] - stations
    u = d / portable.norm(d, axis=2)[:, :, None]
    U = u[:, triples, :]  # (N, T, 3, 3)
    with np.errstate(all="ignore"):
        # Each Gram entry a left-to-right sum of three products (no BLAS).
        G = portable.total(U[..., :, :, None] * U[..., :, None, :], axis=-3)
        # tr(G⁻¹) = (sum of the principal 2×2 minors) / det G for a 3×3 G: closed form,
        # so one singular or NaN triple cannot fail the batch.
        m2 = (
            G[..., 0, 0] * G[..., 1, 1]
            - G[..., 0, 1] ** 2
            + G[..., 0, 0] * G[..., 2, 2]
            - G[..., 0, 2] ** 2
            + G[..., 1, 1] * G[..., 2, 2]
            - G[..., 1, 2] ** 2
        )
        G = np.where(np.isfinite(G), G, 0)
        det = (
            G[..., 0, 0] * (G[..., 1, 1] * G[..., 2, 2] - G[..., 1, 2] * G[..., 2, 1])
            - G[..., 0, 1] * (G[..., 1, 0] * G[..., 2, 2] - G[..., 1, 2] * G[..., 2, 0])
            + G[..., 0, 2] * (G[..., 1, 0] * G[..., 2, 1] - G[..., 1, 1] * G[..., 2, 0])
        )
        gdop = m2 / det
    gdop = np.where(np.isfinite(gdop) & (gdop > 0), gdop, np.inf)
    return triples[np.argmin(gdop, axis=1)]


def solve_triple(stations: FloatArray, ranges: FloatArray, objective: str) -> MultiOutput:
    """Trilaterate the best-conditioned triple; disambiguate with the other stations.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    objective : str
        "triple": the exact solution of the chosen triple is its reference.

    Returns
    -------
    MultiOutput
        With ``triple`` (N, 3); the trilateration's statuses (NO_REAL_SOLUTION where the
        triple's noisy ranges do not meet), COPLANAR_STATIONS with both branches.
    """
    dt = stations.dtype
    first = solve_linear_centred(stations, ranges, "linear_centred")
    backup = solve_eigen(stations, ranges, "squared")
    est = np.where(np.isnan(first.upper), backup.upper, first.upper)
    est = np.where(np.isnan(est), stations.mean(axis=1), est)
    idx = choose_triples(stations, est)
    rows = np.arange(stations.shape[0])[:, None]
    sol = trilaterate(stations[rows, idx], ranges[rows, idx], method=EVALUATION, dtype=dt)
    up, lo = sol.upper, sol.lower

    def misfit(x: FloatArray) -> FloatArray:
        return ((portable.norm(x[:, None, :] - stations, axis=2) - ranges) ** 2).sum(axis=1)

    _, a = centred(stations)
    coplanar, _, normal = shape_flags(a)
    with np.errstate(invalid="ignore"):
        keep_up = misfit(up) <= misfit(lo)
    best = np.where(keep_up[:, None], up, lo)
    pair_up, pair_lo = orient(up, lo, stations, normal)
    upper = np.where(coplanar[:, None], pair_up, best)
    lower = np.where(coplanar[:, None], pair_lo, best)
    status = sol.status.astype(np.uint8) | np.where(coplanar, COPLANAR, 0).astype(np.uint8)
    return MultiOutput(upper.astype(dt), lower.astype(dt), status, idx)


register(
    MultiMethod(
        "best_triple",
        solve_triple,
        "the smallest-GDOP triple through compensated trilateration, branch by residual",
        ("triple",),
    )
)
