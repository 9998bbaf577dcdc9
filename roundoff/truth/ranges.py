"""Ranges from exact points: distances correctly rounded to the data dtype.

A case's true point is a double-double (hi + lo, no float of any working
dtype); its ranges are the exact distances to the stations rounded once, with
a correctly rounded integer square root of exact integers. An exact
construction (a tangency, say) may then move each range a given number of
ulps of the data dtype (:func:`nudge`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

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
    """sqrt(d2)·2^k rounded once to ``bits`` significant bits (to nearest, ties to even),
    then to float64 as mpmath's ``float()`` would (``ldexp``; inf past the range).

    Integer arithmetic only: r = isqrt(d2·4^s) carries at least bits + 2 bits, and r² =
    d2·4^s says whether anything below r was dropped (the sticky bit), which decides the
    rounding exactly. Bit for bit mpmath's correctly rounded ``mpf_sqrt`` (tests/test_truth.py),
    at a fifth of its cost (2.0 µs against 10.3 µs a call).
    """
    if d2 == 0:
        return 0.0
    s = max(0, bits + 2 - (d2.bit_length() + 1) // 2)
    scaled = d2 << (2 * s)
    r = math.isqrt(scaled)
    drop = r.bit_length() - bits
    q, rem = r >> drop, r & ((1 << drop) - 1)
    half = 1 << (drop - 1)
    if rem > half or (rem == half and (r * r != scaled or q & 1)):
        q += 1
    try:
        return math.ldexp(float(q), drop - s + k)
    except OverflowError:
        return math.inf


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
