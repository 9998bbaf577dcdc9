"""The side the data cannot tell: the mirror minimum of a nearly planar station set.

With stations close to one plane the range objective has two local minima, one on
each side of it, whose objectives differ by little: at the given range noise the data
may not say which side the point is on
(docs/multistation.md#the-side-the-data-cannot-tell). Given a solver's answer,
:func:`resolve_side` finds the range minimum nearest it and the one nearest its mirror
image in the stations' least-squares plane (damped Newton on the range objective) and
applies the side test of :func:`side_statistic` to the two: where it fails, the answer
carries AMBIGUOUS_SIDE and both candidates as ``upper``/``lower``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core import portable
from roundoff.core.contract import FloatArray
from roundoff.core.status import MULTI_STATUS_DTYPE, NO_ANSWER, Status
from roundoff.multi._common import centred, orient, shape_flags
from roundoff.multi.iterative import levenberg_marquardt
from roundoff.multi.registry import MultiOutput
from roundoff.truth.side import SIDE_Z

_AMBIGUOUS = int(Status.AMBIGUOUS_SIDE)
_SKIP = int(NO_ANSWER) | int(Status.COPLANAR_STATIONS)


def side_statistic(
    stations: FloatArray, ranges: FloatArray, first: FloatArray, second: FloatArray, sigma: Any
) -> FloatArray:
    """How many standard deviations apart the two candidates' χ² are.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    first, second : ndarray, shape (N, 3)
        The two candidates (same length unit).
    sigma : ndarray, shape (N, n) or broadcastable
        Range noise σᵢ per station, > 0.

    Returns
    -------
    ndarray, shape (N,)
        q = |Δχ²| / (2‖δ/σ‖), Δχ² = Σ δᵢ(e₁ᵢ + e₂ᵢ)/σᵢ² (the difference of the two χ²
        written without cancelling them), δᵢ = ‖x₂ − aᵢ‖ − ‖x₁ − aᵢ‖, eₖᵢ the
        residuals; 0 where δ = 0 (the two are the same explanation of the data).
        Compare with :data:`roundoff.truth.side.SIDE_Z`.
    """
    d1 = portable.norm(first[:, None, :] - stations, axis=2)
    d2 = portable.norm(second[:, None, :] - stations, axis=2)
    w = 1 / np.broadcast_to(np.asarray(sigma, dtype=stations.dtype), ranges.shape)
    delta = d2 - d1
    chi2 = portable.total(delta * w * w * ((d1 - ranges) + (d2 - ranges)), axis=1)
    spread = 2 * np.sqrt(portable.total((delta * w) ** 2, axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.abs(chi2) / spread
    return np.where(spread > 0, q, 0).astype(stations.dtype, copy=False)


def resolve_side(
    stations: FloatArray, ranges: FloatArray, out: MultiOutput, sigma: FloatArray
) -> MultiOutput:
    """A solver's answers with the side test applied (module docstring).

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
        In the compute dtype, as the solver saw them.
    ranges : ndarray, shape (N, n)
    out : MultiOutput
        The solver's answers to them.
    sigma : ndarray, shape (N, n)
        Range noise per station (same unit); a case with some σᵢ = 0 is never flagged.

    Returns
    -------
    MultiOutput
        ``status`` in MULTI_STATUS_DTYPE; where the side test fails, AMBIGUOUS_SIDE and
        (upper, lower) = the answer and the other side's minimum, upper on the side the
        stations' normal ν points to (as for COPLANAR_STATIONS). Cases with no answer,
        COPLANAR_STATIONS, or no distinct minimum on the other side are as they were.
    """
    status = out.status.astype(MULTI_STATUS_DTYPE)
    c, a = centred(stations)
    _, _, normal = shape_flags(a)
    x1 = out.upper - c
    with np.errstate(all="ignore"):
        rows = np.flatnonzero(
            ((status & _SKIP) == 0) & np.isfinite(x1).all(axis=1) & (sigma > 0).all(axis=1)
        )
    if not rows.size:
        return MultiOutput(out.upper, out.lower, status, out.triple)
    nu = normal[rows]
    with np.errstate(all="ignore"):
        # The test is about the data, not the solver: it compares the range minima on
        # the two sides, the one nearest the answer (Newton from it: at once where the
        # answer is one) and the one nearest its mirror image.
        p0 = x1[rows]
        both = np.concatenate([p0, p0 - (2 * (p0 * nu).sum(axis=1))[:, None] * nu])
        aa, rr = a[rows], ranges[rows]
        x, converged = levenberg_marquardt(
            np.concatenate([aa, aa]), np.concatenate([rr, rr]), both, "range", newton=True
        )
        p, x2 = x[: rows.size], x[rows.size :]
        converged = converged[: rows.size] & converged[rows.size :]
        h1, h2 = (p * nu).sum(axis=1), (x2 * nu).sum(axis=1)
        q = side_statistic(aa, rr, p, x2, sigma[rows])
    # The other side's minimum, not the answer found again (one minimum near the plane).
    other = converged & (np.sign(h1) * np.sign(h2) < 0)
    hit = rows[other & (q < SIDE_Z)]
    if not hit.size:
        return MultiOutput(out.upper, out.lower, status, out.triple)
    second = np.empty_like(x1)
    second[rows] = x2
    up, lo = orient(x1[hit], second[hit], stations[hit], normal[hit])
    upper, lower = out.upper.copy(), out.lower.copy()
    upper[hit], lower[hit] = up + c[hit], lo + c[hit]
    status[hit] |= _AMBIGUOUS
    return MultiOutput(upper, lower, status, out.triple)
