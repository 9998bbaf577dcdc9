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


#: The common signature: stations (N, 3, 3) and ranges (N, 3), both already in
#: the compute dtype, finite, ranges non-negative.
Evaluate = Callable[[FloatArray, FloatArray], MethodOutput]
