"""roundoff: which way to evaluate closed-form trilateration, settled by measurement.

Evaluations of Thomas & Ros' formula (12) ("Revisiting Trilateration for Robot
Localization", IEEE Trans. Robotics 21(1), 2005) and its baselines, in float32
and float64, against an exact ground truth (:mod:`roundoff.truth`).

The stages, lowest first (an import only ever goes down; ``make test`` checks it):
``core`` → ``truth`` → ``kernels`` → ``methods`` → ``api`` → ``multi`` → ``cases`` /
``metrics`` / ``analysis`` → ``tracking`` → ``localize`` → ``report`` → ``harness`` →
``cli``.

More than three stations: :func:`multilaterate` (least squares; :mod:`roundoff.multi`).
Tracking: :func:`track` (Kalman filters over range tracks; :mod:`roundoff.tracking`).
"""

from typing import Any

from roundoff.api import DEFAULT_METHOD, precompute, trilaterate
from roundoff.core.solution import Solution
from roundoff.core.status import Status
from roundoff.methods import get_method, method_names
from roundoff.multi import DEFAULT_MULTI_METHOD, MultiSolution, multi_method_names, multilaterate

__all__ = [
    "DEFAULT_METHOD",
    "DEFAULT_MULTI_METHOD",
    "MultiSolution",
    "Solution",
    "Status",
    "get_method",
    "method_names",
    "multi_method_names",
    "multilaterate",
    "precompute",
    "track",
    "trilaterate",
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    # roundoff.track on first use: ``import roundoff`` does not import the filters.
    if name == "track":
        from roundoff.tracking import track

        return track
    raise AttributeError(f"module 'roundoff' has no attribute {name!r}")
