"""Fingerprints of generated cases: a SHA-256 of a family's arrays, byte for byte.

A seed must give the same cases on every machine (docs/reproducibility.md). The digests below are
what the tests compare with a committed table, and what ``roundoff cases --hash``
prints for a reader to compare with theirs.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from roundoff.cases.model import Family
from roundoff.cases.multistation import MultiFamily


def _update(h: Any, *arrays: Any) -> None:
    for a in arrays:
        arr = np.ascontiguousarray(a)
        h.update(str(arr.dtype).encode())
        h.update(str(arr.shape).encode())
        h.update(arr.tobytes())


def family_digest(family: Family, dtype: Any, instances: int | None = None) -> str:
    """SHA-256 of a three-station family's cases in one data dtype.

    Covers, block after block, the sweep values, the stations (float64, unrounded),
    the ranges (in ``dtype``), the true points and the case ids.

    Parameters
    ----------
    family : Family
    dtype : float32 or float64
    instances : int, optional
        Cases per sweep value (default the family file's).

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    h = hashlib.sha256()
    for index, block, count in family.blocks(instances):
        b = family.generate_block(dtype, index, block, count, instances)
        _update(h, b.values, b.stations, b.ranges, b.points, b.case_ids)
    return h.hexdigest()


def multi_family_digest(family: MultiFamily, dtype: Any, instances: int | None = None) -> str:
    """SHA-256 of a multi-station family's cases in one data dtype, every n and sweep value.

    Parameters
    ----------
    family : MultiFamily
    dtype : float32 or float64
    instances : int, optional
        Cases per (n, sweep value) (default the family file's).

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    h = hashlib.sha256()
    for n in family.stations:
        for index in range(len(family.values)):
            b = family.generate(dtype, n, index, instances)
            # Each station's σ where the family's anchors differ (so the digest covers
            # the weights); the per-case σ otherwise, as the table always held.
            sigma = b.sigma if b.anchor_noise is None else b.station_sigma
            _update(h, b.stations, b.ranges, b.point, sigma, b.ids)
    return h.hexdigest()
