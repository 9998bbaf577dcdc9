"""roundoff: which way to evaluate closed-form trilateration, settled by measurement.

Evaluations of Thomas & Ros' formula (12) ("Revisiting Trilateration for Robot
Localization", IEEE Trans. Robotics 21(1), 2005) and its baselines, in float32
and float64, against an exact ground truth (:mod:`roundoff.truth`).
"""

from roundoff.api import DEFAULT_METHOD, trilaterate
from roundoff.methods import get_method, method_names
from roundoff.solution import Solution
from roundoff.status import Status

__all__ = ["DEFAULT_METHOD", "Solution", "Status", "get_method", "method_names", "trilaterate"]
__version__ = "0.1.0"
