"""The references of the multi-station sweep: each objective's truth of a block (the
weighted one where the family's anchors differ), the range truth started from every
solver's answers, the nearest certified local minimum of a solver that stopped in
another, and the σ the CRB takes."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff import truth
from roundoff.cases.multistation import MultiCaseBatch
from roundoff.core import portable
from roundoff.core.dtypes import PRECISION_BITS


def _crb_sigma(batch: MultiCaseBatch) -> Any:
    """σ as the CRB takes it: per case (N,) where the anchors are alike (the bound as
    before, bit for bit), per station (N, n) where they differ."""
    return batch.sigma if batch.anchor_noise is None else batch.station_sigma


def _truth_for(
    batch: MultiCaseBatch, dtype: str, objective: str, cache: dict[str, Any], triple: Any = None
) -> Any:
    if objective == "triple":
        rows = np.arange(batch.stations.shape[0])[:, None]
        st = batch.stations[rows, triple]
        rg = batch.ranges.astype(np.float64)[rows, triple]
        return truth.solve(st, rg, dtype=dtype)
    if objective not in cache:
        # A family whose anchors differ: the weighted objective (its solvers weigh).
        sigma = None if batch.anchor_noise is None else batch.station_sigma
        cache[objective] = truth.multilaterate(
            batch.stations, batch.ranges, objective=objective, dtype=dtype, sigma=sigma
        )
    return cache[objective]


def _local_reference(
    st: Any, rg: Any, sol: Any, pairs: Any, ts: Any, dt: str, prec: str, sigma: Any = None
) -> tuple[Any, Any]:
    """Range least squares has local minima: where a solver stopped far from the global
    one, judge it against the certified local minimum it was converging to (its
    numerical accuracy), and mark the case ``other_minimum`` (a global failure, which
    the statistics see)."""
    (uh, ul), (lh, ll) = pairs
    up = sol.upper.astype(np.float64)
    bits = PRECISION_BITS[prec]
    with np.errstate(invalid="ignore"):
        # Far from both exact branches (two where the side is ambiguous).
        gap = np.fmin(np.abs(up - uh).max(axis=1), np.abs(up - lh).max(axis=1))
        far = gap > portable.exp2(-bits / 2) * np.fmax(
            np.abs(uh).max(axis=1), np.abs(st).max(axis=(1, 2))
        )
    far &= (ts == 0) & (sol.status == 0) & np.isfinite(up).all(axis=1)
    other = np.zeros(st.shape[0], dtype=bool)
    if not far.any():
        return pairs, other
    sg = None if sigma is None else sigma[far]
    (hi, lo), found = truth.nearest_local_minimum(st[far], rg[far], up[far], dtype=dt, sigma=sg)
    idx = np.flatnonzero(far)[found]
    uh, ul, lh, ll = uh.copy(), ul.copy(), lh.copy(), ll.copy()
    uh[idx], ul[idx], lh[idx], ll[idx] = hi[found], lo[found], hi[found], lo[found]
    other[idx] = True
    return ((uh, ul), (lh, ll)), other


def _range_truth(
    batch: MultiCaseBatch, dtype: str, j: int, sizes: list[int], solved: list[Any]
) -> Any:
    """The range truth of one block, started also from every range solver's answers
    (both branches, every precision) to its cases — but a per_row solver's (scipy): two
    runs of MINPACK on the same inputs in two processes have given different points in
    flat valleys (m_near_collinear, n = 12: 3 of its 80 rows), and the truth must not
    inherit that."""
    n = sizes[j]
    extra = []
    for _, _, m, counts, sol in solved:
        if sol.objective != "range" or m.per_row:
            continue
        first = sum(counts[:j])
        for branch in (sol.upper, sol.lower):
            pts = np.full((n, 3), np.nan)
            pts[: counts[j]] = np.asarray(branch[first : first + counts[j]], dtype=np.float64)
            extra.append(pts)
    starts = np.stack(extra, axis=1) if extra else None
    return truth.multilaterate(
        batch.stations,
        batch.ranges,
        objective="range",
        dtype=dtype,
        starts=starts,
        sigma=batch.station_sigma,
    )


def _sides_of(ref: Any) -> tuple[Any, Any]:
    """The range truth's statuses (its side test) and where its two candidates round to
    one point of the data dtype (there one answer is as right as two)."""
    up, lo = ref.rounded()
    return np.asarray(ref.status).astype(np.int64), (up == lo).all(axis=1)
