"""Kalman filtering over range tracks, judged against the exact recursion.

:func:`track` runs a filter (a coupling of :data:`COUPLINGS` in a covariance form of
:data:`FORMS`) over a batch of tracks; :mod:`roundoff.truth.tracking` replays the same
recursion on the same rounded inputs exactly; :mod:`roundoff.tracking.judge` measures
both ways (in units of u against that recursion; NEES, NIS and RMSE over the posterior
Cramér–Rao bound against the truth of the motion). A user's own filter joins them
through :func:`register_filter` (:mod:`roundoff.tracking.user`: judged statistically).
"""

from roundoff.tracking.filters import track
from roundoff.tracking.forms import FORMS
from roundoff.tracking.model import COUPLINGS, FAILED, NO_FIX, NOT_PD, TrackResult
from roundoff.tracking.user import filter_names, register_filter

__all__ = [
    "COUPLINGS",
    "FAILED",
    "FORMS",
    "NOT_PD",
    "NO_FIX",
    "TrackResult",
    "filter_names",
    "register_filter",
    "track",
]
