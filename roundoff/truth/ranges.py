"""Ranges from exact points: distances correctly rounded to the data dtype.

A case's true point is a double-double (hi + lo, no float of any working
dtype); its ranges are the exact distances to the stations rounded once, with
mpmath's correctly rounded square root of exact integers. An exact
construction (a tangency, say) may then move each range a given number of
ulps of the data dtype (:func:`nudge`).
"""

from __future__ import annotations

from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt
from mpmath import libmp

from roundoff.core.dtypes import float_dtype
from roundoff.truth.dyadic import scaled_integers

FloatArray = npt.NDArray[np.float64]


def nudge(ranges: npt.NDArray[np.floating[Any]], ulps: FloatArray) -> npt.NDArray[Any]:
    """Each range moved a given number of ulps of its own dtype.

    Parameters
    ----------
    ranges : ndarray, shape (N, 3)
        Ranges in their data dtype.
    ulps : ndarray, shape (N, 3)
        Integer steps, either sign (towards +inf or towards 0).

    Returns
    -------
    ndarray, shape (N, 3)
        The moved ranges, in the dtype of ``ranges``.
    """
    out = ranges.copy()
    steps = np.asarray(ulps, dtype=np.int64)
    for k in range(int(np.abs(steps).max(initial=0))):
        up, down = steps > k, steps < -k
        out = np.where(up, np.nextafter(out, np.inf), np.where(down, np.nextafter(out, 0), out))
    return out.astype(ranges.dtype)


def _round_sqrt(d2: int, k: int, bits: int) -> float:
    # mpmath's square root is correctly rounded at the requested precision.
    root = libmp.mpf_sqrt(libmp.from_int(d2), bits, libmp.round_nearest)
    return float(mpmath.mpf(libmp.mpf_shift(root, k)))


_round_sqrt_u = np.frompyfunc(_round_sqrt, 3, 1)


def exact_ranges(
    stations: FloatArray, points_hi: FloatArray, points_lo: FloatArray, dtype: Any
) -> npt.NDArray[np.floating[Any]]:
    """Distances from double-double points to the stations, correctly rounded.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        float64, the unrounded geometry.
    points_hi, points_lo : ndarray, shape (N, 3)
        The true points as hi + lo (exact sums of two float64 arrays).
    dtype : float32 or float64
        The data dtype of the ranges.

    Returns
    -------
    ndarray, shape (N, 3)
        |p4 - p_i| correctly rounded to ``dtype`` (inf where it overflows).
    """
    dt = float_dtype(dtype, argument="dtype")
    n = stations.shape[0]
    ints, k = scaled_integers(
        np.concatenate([stations.reshape(n, 9), points_hi, points_lo], axis=1)
    )
    p = [ints[:, 9 + j] + ints[:, 12 + j] for j in range(3)]
    out = np.empty((n, 3))
    bits = np.finfo(dt).nmant + 1
    for i in range(3):
        d2 = sum((p[j] - ints[:, 3 * i + j]) ** 2 for j in range(3))
        out[:, i] = _round_sqrt_u(d2, k.astype(object), bits).astype(np.float64)
    with np.errstate(over="ignore"):
        return out.astype(dt)
