"""Rounding a float64 double-double to float32 correctly (no I/O): the exact truth's
float32 answers, and the float64 stage of ``certified`` (which must leave a value on a
float32 midpoint to the exact evaluation)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

#: Halfway between the largest float32 and 2^128: at or above it a value rounds to inf
#: (exactly on it, ties to even: inf), below it to the largest float32.
FLOAT32_OVERFLOW_MIDPOINT = 2.0**128 - 2.0**103


def round_pair_to_float32(
    hi: npt.NDArray[np.float64], lo: npt.NDArray[np.float64]
) -> npt.NDArray[np.float32]:
    """Correctly round a float64 double-double to float32.

    Rounding hi alone is right except where hi sits exactly on a float32 midpoint
    and lo says on which side the value really lies.

    Parameters
    ----------
    hi : ndarray of float64
        The float64 rounding of the value.
    lo : ndarray of float64
        The remainder (value - hi) rounded.

    Returns
    -------
    ndarray of float32
        The value rounded once to float32.
    """
    r, diff, toward, tie = _float32_rounding(hi)
    # An exact tie (lo = 0) is already rounded to even by astype.
    return np.where(tie & (np.sign(lo) == np.sign(diff)), toward, r)


def on_float32_midpoint(hi: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """Where a float64 value is exactly halfway between two float32 numbers (the one place
    where rounding it to float32 may differ from rounding its exact value).

    Parameters
    ----------
    hi : ndarray of float64

    Returns
    -------
    ndarray of bool
        Its shape.
    """
    return _float32_rounding(hi)[3]


def _float32_rounding(hi: npt.NDArray[np.float64]) -> tuple[npt.NDArray[Any], ...]:
    """r = hi in float32, hi - r (exact), r's neighbour on hi's side, hi on their midpoint."""
    with np.errstate(over="ignore", invalid="ignore"):
        r = hi.astype(np.float32)
        diff = hi - r.astype(np.float64)
        toward = np.nextafter(r, np.where(diff > 0, np.float32(np.inf), np.float32(-np.inf)))
        tie = (diff != 0) & (np.abs(diff) * 2 == np.abs(toward.astype(np.float64) - r))
        # Beyond float32's range r is ±inf and the test above reads inf = inf for every
        # hi there: the one midpoint is the overflow threshold itself.
        tie = np.where(np.isinf(r), np.abs(hi) == FLOAT32_OVERFLOW_MIDPOINT, tie)
    return r, diff, toward, tie
