"""Ground truth: exact integer arithmetic, dyadic conversion, the reference solver and
ranges correctly rounded from exact points (DESIGN §5)."""

from roundoff.truth.ranges import exact_ranges, nudge
from roundoff.truth.solver import DEFAULT_PREC, ExactSolution, round_pair_to_float32, solve

__all__ = [
    "DEFAULT_PREC",
    "ExactSolution",
    "exact_ranges",
    "nudge",
    "round_pair_to_float32",
    "solve",
]
