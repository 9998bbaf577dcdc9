"""Error metrics of DESIGN §7, measured against the exact truth.

Pure functions of arrays: no I/O.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.dtypes import unit_roundoff
from roundoff.solution import Solution
from roundoff.truth import ExactSolution

FloatArray = npt.NDArray[np.float64]


def coordinate_scale(stations: npt.NDArray[Any], truth: ExactSolution) -> FloatArray:
    """S = max(‖p±*‖∞, max |station coordinate|), per case (batch shape).

    stations: (..., 3, 3) as rounded to the data dtype.
    """
    up, lo = truth.to_float64()
    st = np.abs(np.asarray(stations, dtype=np.float64)).max(axis=(-2, -1))
    with np.errstate(invalid="ignore"):
        return np.fmax(st, np.fmax(np.abs(up).max(axis=-1), np.abs(lo).max(axis=-1)))


def absolute_error(solution: Solution, truth: ExactSolution) -> FloatArray:
    """err = max over branches of ‖p̂ - p*‖₂ (batch shape), float64.

    The difference is taken against the exact values held to ~106 bits
    (hi + lo), so errors below one float64 ulp are measured, not rounded away.
    """
    (uh, ul), (lh, ll) = truth.to_float64_pair()
    du = (solution.upper.astype(np.float64) - uh) - ul
    dl = (solution.lower.astype(np.float64) - lh) - ll
    return np.maximum(np.linalg.norm(du, axis=-1), np.linalg.norm(dl, axis=-1))


def error_in_units(
    solution: Solution, truth: ExactSolution, stations: npt.NDArray[Any]
) -> FloatArray:
    """e_u = err / (u · S), u the unit roundoff of the data dtype. NaN where no answer."""
    u = unit_roundoff(solution.dtype)
    with np.errstate(invalid="ignore", divide="ignore"):
        return absolute_error(solution, truth) / (u * coordinate_scale(stations, truth))


def bits_lost(e_u: npt.NDArray[Any]) -> FloatArray:
    """log2(max(e_u, 1)): bits of the working precision lost (NaN stays NaN)."""
    with np.errstate(invalid="ignore"):
        return np.log2(np.fmax(e_u, 1.0)) if np.ndim(e_u) else np.log2(max(float(e_u), 1.0))


def _ordinal(x: npt.NDArray[Any]) -> npt.NDArray[np.int64]:
    """Map floats to integers so that adjacent floats are adjacent integers."""
    if x.dtype == np.float32:
        i = x.view(np.int32).astype(np.int64)
        return np.where(i < 0, np.int64(-(2**31)) - i, i)
    i = x.view(np.int64)
    # -0.0 and 0.0 both map to 0; negatives count downwards from there.
    return np.where(i < 0, np.iinfo(np.int64).min - i, i)


def bits_of_error(solution: Solution, truth: ExactSolution) -> FloatArray:
    """Worst per-coordinate bits of error log2(1 + #floats between p̂ and p*) (Herbie's count).

    p* is rounded correctly to the data dtype first. Batch shape; NaN where no answer.
    """
    tu, tl = truth.rounded()
    per_branch = []
    for hat, ref in ((solution.upper, tu), (solution.lower, tl)):
        ok = np.isfinite(hat) & np.isfinite(ref)
        a = _ordinal(np.where(ok, hat, 0).astype(solution.dtype))
        b = _ordinal(np.where(ok, ref, 0).astype(solution.dtype))
        # The difference of two ordinals can overflow int64 only for float64
        # values of opposite sign far apart; go through float64 for the count.
        gap = np.abs(a.astype(np.float64) - b.astype(np.float64))
        bits = np.log2(1.0 + gap)
        per_branch.append(np.where(ok, bits, np.nan).max(axis=-1))
    return np.maximum(per_branch[0], per_branch[1])
