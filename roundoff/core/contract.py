"""The contract between the stages: what every evaluation takes and returns.

It lives below the methods so that the solver, the truth and the metrics can
speak of an evaluation's output without importing the methods package.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.floating[Any]]


class MethodOutput(NamedTuple):
    """What an evaluation returns for N cases, all in the compute dtype.

    upper, lower: (N, 3) arrays (docs/math.md#formula-12-and-the-branch-order); status: (N,) uint8
    flags of :class:`roundoff.Status` that the evaluation itself decided
    (NO_REAL_SOLUTION, DEGENERATE_STATIONS, OVERFLOW).
    """

    upper: FloatArray
    lower: FloatArray
    status: npt.NDArray[np.uint8]


def positive_nans(*arrays: FloatArray) -> None:
    """Write every NaN entry of the arrays, in place, as numpy's ``np.nan`` (the positive
    quiet NaN).

    The sign bit of a NaN that arithmetic produced is the processor's choice (x86 sets
    it, 64-bit ARM does not), and a compiled kernel and its numpy form, equal number for
    number, made NaNs of opposite signs (compensated float32: 11 of 200 needle cases), so
    that the bytes of an answer depended on which of the two had answered. A finite sum
    shows a clean array in one reduction.

    Parameters
    ----------
    *arrays : ndarray
        Float arrays, changed in place.
    """
    for a in arrays:
        with np.errstate(over="ignore", invalid="ignore"):
            if a.size == 0 or np.isfinite(a.sum()):
                continue
        a[np.isnan(a)] = np.nan


#: The common signature: stations (N, 3, 3) and ranges (N, 3), both already in
#: the compute dtype, finite, ranges non-negative.
Evaluate = Callable[[FloatArray, FloatArray], MethodOutput]
