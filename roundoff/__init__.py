"""roundoff: which way to evaluate closed-form trilateration, settled by measurement.

Evaluations of Thomas & Ros' formula (12) ("Revisiting Trilateration for Robot
Localization", IEEE Trans. Robotics 21(1), 2005) and its baselines, in float32
and float64, against an exact ground truth (:mod:`roundoff.truth`).

The stages, lowest first (an import only ever goes down; ``make test`` checks it):
``core`` → ``truth`` → ``kernels`` → ``methods`` → ``api`` → ``cases`` / ``metrics`` /
``analysis`` → ``localize`` → ``report`` → ``harness`` → ``cli``.
"""

from roundoff.api import DEFAULT_METHOD, precompute, trilaterate
from roundoff.core.solution import Solution
from roundoff.core.status import Status
from roundoff.methods import get_method, method_names

__all__ = [
    "DEFAULT_METHOD",
    "Solution",
    "Status",
    "get_method",
    "method_names",
    "precompute",
    "trilaterate",
]
__version__ = "0.1.0"
