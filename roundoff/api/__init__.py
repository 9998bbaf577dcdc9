"""The user-facing solver: :func:`trilaterate` (statuses finished in one place) and
:func:`precompute` (Manolakis' constants kept for tracking)."""

from roundoff.api.precomputed import ManolakisConstants, precompute
from roundoff.api.solve import DEFAULT_METHOD, evaluate_batch, input_status, trilaterate

__all__ = [
    "DEFAULT_METHOD",
    "ManolakisConstants",
    "evaluate_batch",
    "input_status",
    "precompute",
    "trilaterate",
]
