"""Kalman filtering over range tracks, judged against the exact recursion.

:func:`track` runs a filter (a coupling of :data:`COUPLINGS` in a covariance form of
:data:`FORMS`) over a batch of tracks; :mod:`roundoff.truth.tracking` replays the same
recursion on the same rounded inputs exactly; :mod:`roundoff.tracking.judge` measures
both ways (in units of u against that recursion; NEES, NIS and RMSE over the posterior
Cramér–Rao bound against the truth of the motion).
"""

from roundoff.tracking.filters import COUPLINGS, FAILED, NO_FIX, NOT_PD, TrackResult, track
from roundoff.tracking.forms import FORMS

__all__ = ["COUPLINGS", "FAILED", "FORMS", "NOT_PD", "NO_FIX", "TrackResult", "track"]
