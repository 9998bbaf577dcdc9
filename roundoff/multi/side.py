"""The side the data cannot tell: the mirror minimum of a nearly planar station set.

With stations close to one plane the range objective has two local minima, one on
each side of it, whose objectives differ by little: at the given range noise the data
may not say which side the point is on
(docs/multistation.md#the-side-the-data-cannot-tell). Given a solver's answer,
:func:`resolve_side` finds the range minimum nearest it and the lowest it reaches on
the other side of the stations' least-squares plane (damped Newton on the range
objective, from the answer's mirror image and beyond) and applies the side test of
:func:`side_statistic` to the two: where it fails, the answer carries AMBIGUOUS_SIDE and
both candidates as ``upper``/``lower``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.core.contract import FloatArray
from roundoff.core.status import MULTI_STATUS_DTYPE, NO_ANSWER, Status
from roundoff.multi._common import centred, orient, shape_flags
from roundoff.multi.compensated import refine as compiled_refine
from roundoff.multi.registry import MultiOutput
from roundoff.truth.side import SIDE_Z

#: Iterations at most of the search for the two sides' minima (compensated_newton's
#: iteration: double-word, cylindrical about a nearly straight station set). Measured on
#: newton's answers, 40 cases per n and sweep value, float64 and float32, m_near_collinear,
#: m_lowered_anchor, m_near_coplanar and m_uwb_room: every flag the same from 24 to 300
#: steps; at 20 one far-side minimum of m_lowered_anchor (n = 4, the truth's ambiguous case)
#: was not reached. Beyond that it is a cost cap: a search that does not settle in 40 steps
#: of Newton is not converging. (The numpy damped Newton used before needed 150: it crawls
#: along the flat ring about a line.)
SEARCH_STEPS = 40

#: A side search's minimization: (stations, the same centred, ranges, starts, max_iter,
#: and ``weights=`` where the objective has them) → (points, converged), the starts and
#: points relative to the stations' centroid (``centred``'s).
Refine = Callable[..., tuple[FloatArray, Any]]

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
    stations: FloatArray,
    ranges: FloatArray,
    out: MultiOutput,
    sigma: FloatArray,
    refine: Refine | None = None,
    weights: FloatArray | None = None,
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
    refine : callable, optional
        ``refine(st, a, r, starts, max_iter) -> (x, converged)``: the range minimization
        the search runs from its starts (stations (m, n, 3) as given and centred, ranges
        (m, n), starts and points (m, 3) relative to the stations' centroid); default
        ``compensated_newton``'s compiled iteration (:func:`roundoff.multi.compensated.refine`)
        for every solver: the test is about the data, so every solver's answer is judged
        with the same search, and the compiled one is both the most accurate we have and
        fast (the numpy damped Newton it replaced was 42% of a quick report's
        multi-station sweep).
    weights : ndarray, shape (N, n), optional
        The objective's station weights (:func:`roundoff.core.inputs.station_weights`):
        the search minimizes Σwᵢρᵢ² (default all 1).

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
        wr = None if weights is None else weights[rows]
        p, x2, found = _two_minima(
            stations[rows], a[rows], ranges[rows], x1[rows], nu, refine or compiled_refine, wr
        )
        q = side_statistic(a[rows], ranges[rows], p, x2, sigma[rows])
    # The other side's minimum, not the answer found again (one minimum near the plane),
    # and a point apart from the answer in the user's coordinates: far from the origin
    # the two can round to one point, which the dtype cannot tell apart either.
    apart = ((x2 + c[rows]) != (x1[rows] + c[rows])).any(axis=1)
    hit = rows[found & apart & (q < SIDE_Z)]
    if not hit.size:
        return MultiOutput(out.upper, out.lower, status, out.triple)
    second = np.empty_like(x1)
    second[rows] = x2
    up, lo = orient(x1[hit], second[hit], stations[hit], normal[hit])
    upper, lower = out.upper.copy(), out.lower.copy()
    upper[hit], lower[hit] = up + c[hit], lo + c[hit]
    status[hit] |= _AMBIGUOUS
    return MultiOutput(upper, lower, status, out.triple)


def _two_minima(
    st: FloatArray,
    aa: FloatArray,
    rr: FloatArray,
    p0: FloatArray,
    nu: FloatArray,
    refine: Refine,
    weights: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]]:
    """The range minima nearest an answer p0 and on the other side of the plane through
    0 with normal nu (centred coordinates), and where both were found.

    The test is about the data, not the solver: it compares the range minima on the two
    sides, the one nearest the answer (Newton from it: at once where the answer is one)
    and the lower of those Newton reaches from two starts on the far side: the mirror
    image, and twice its distance from the answer but at least a tenth of the stations'
    size (from the image alone Newton missed the other minimum in 2.5% of m_uwb_room;
    near the plane the image is the answer itself).
    """
    h0 = (p0 * nu).sum(axis=1)[:, None]
    size = np.sqrt((aa * aa).sum(axis=2).max(axis=1))[:, None]
    push = np.fmax(4 * np.abs(h0), size * aa.dtype.type(0.1)) * np.sign(h0)
    starts = np.concatenate([p0, p0 - 2 * h0 * nu, p0 - push * nu])
    three = (np.concatenate([st] * 3), np.concatenate([aa] * 3), np.concatenate([rr] * 3))
    if weights is None:
        x, ok = refine(*three, starts, SEARCH_STEPS)
    else:
        x, ok = refine(*three, starts, SEARCH_STEPS, weights=np.concatenate([weights] * 3))
    wt = np.ones_like(rr) if weights is None else weights
    m = p0.shape[0]
    p, x2, x3 = x[:m], x[m : 2 * m], x[2 * m :]
    h1, h2, h3 = ((y * nu).sum(axis=1) for y in (p, x2, x3))
    f2, f3 = (
        portable.total(wt * (portable.norm(y[:, None] - aa, axis=2) - rr) ** 2, axis=1)
        for y in (x2, x3)
    )
    far2 = ok[m : 2 * m] & (np.sign(h1) * np.sign(h2) < 0)
    far3 = ok[2 * m :] & (np.sign(h1) * np.sign(h3) < 0)
    take3 = far3 & (~far2 | (f3 < f2))
    return p, np.where(take3[:, None], x3, x2), ok[:m] & (far2 | far3)
