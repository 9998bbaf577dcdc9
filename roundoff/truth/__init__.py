"""Ground truth: exact integer arithmetic, dyadic conversion, the reference solver and ranges
correctly rounded from exact points (docs/truth.md#ranges-of-a-true-point); least-squares minimizers
for more than three stations (``multilaterate``)."""

from roundoff.truth.float32 import round_pair_to_float32
from roundoff.truth.multistation import (
    OBJECTIVES,
    LeastSquaresTruth,
    multilaterate,
    nearest_local_minimum,
)
from roundoff.truth.ranges import exact_ranges, nudge
from roundoff.truth.rounded import solve_rounded
from roundoff.truth.solver import DEFAULT_PREC, ExactSolution, solve

__all__ = [
    "DEFAULT_PREC",
    "OBJECTIVES",
    "ExactSolution",
    "LeastSquaresTruth",
    "exact_ranges",
    "multilaterate",
    "nearest_local_minimum",
    "nudge",
    "round_pair_to_float32",
    "solve",
    "solve_rounded",
]
