"""Floats as exact binary rationals: scaling a batch to Python integers.

Every finite float is m · 2^e with an integer m; a case's twelve inputs share
the smallest such exponent, so the case becomes twelve integers and one
exponent, exactly.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import numpy.typing as npt


def scaled_integers(
    values: npt.NDArray[np.floating[Any]],
) -> tuple[npt.NDArray[np.object_], npt.NDArray[np.int64]]:
    """Floats as exact integers times a power of two, one exponent per row.

    Each row gets the smallest exponent that keeps all its entries integral
    (trailing zero bits are stripped, so the integers are as small as exact
    scaling allows).

    Parameters
    ----------
    values : ndarray, shape (N, K)
        Finite float32 or float64 values.

    Returns
    -------
    integers : ndarray of object, shape (N, K)
        Python ints I with values = I · 2^k.
    exponents : ndarray of int64, shape (N,)
        k per row.
    """
    v = np.asarray(values, dtype=np.float64)  # float32 → float64 is exact
    if v.ndim != 2:
        raise ValueError(f"values must have shape (N, K), got {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError("values must be finite")
    mant, expo = np.frexp(v)
    m = np.ldexp(mant, 53).astype(np.int64)  # exact: |mant| < 1 has 53 bits
    e = expo.astype(np.int64) - 53
    nz = m != 0
    low = np.where(nz, np.abs(m) & -np.abs(m), 1)  # lowest set bit
    tz = np.frexp(low.astype(np.float64))[1].astype(np.int64) - 1
    m = np.where(nz, m >> tz, 0)
    e = np.where(nz, e + tz, np.iinfo(np.int64).max)
    k = e.min(axis=1)
    k = np.where(k == np.iinfo(np.int64).max, 0, k)  # an all-zero row
    shift = np.where(nz, e - k[:, None], 0)
    ints = m.astype(object) << shift.astype(object)
    return ints, k


def integer_case(stations: npt.NDArray[Any], ranges: npt.NDArray[Any]) -> tuple[Any, ...]:
    """One case of n stations as integers in its unit 2^k.

    Parameters
    ----------
    stations : ndarray, shape (n, 3)
    ranges : ndarray, shape (n,)

    Returns
    -------
    (A, R, k)
        The stations (n integer 3-vectors) and ranges (n ints) in units of 2^k, exactly:
        fresh lists, whatever the caller does with them.
    """
    values = np.concatenate([stations.ravel(), ranges]).astype(np.float64)
    A, R, k = _integers_kept(values.tobytes())
    return [list(a) for a in A], list(R), k


@functools.lru_cache(maxsize=4096)
def _integers_kept(values: bytes) -> tuple[Any, ...]:
    """:func:`integer_case` of a case's float64 values (stations, then ranges): a sweep
    asks for every objective's truth of the same cases, so the last few thousand are
    kept."""
    row64 = np.frombuffer(values, dtype=np.float64)
    n = row64.size // 4
    ints, k = scaled_integers(row64[None])
    row = [int(i) for i in ints[0]]
    return tuple(tuple(row[3 * i : 3 * i + 3]) for i in range(n)), tuple(row[3 * n :]), int(k[0])
