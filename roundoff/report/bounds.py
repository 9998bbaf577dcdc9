"""The rigorous lower bound on a sample of each multi-station family, for the report's
coverage table (pure: computes, returns counts)."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.cases.multistation import load_multi_families
from roundoff.core.inputs import station_weights
from roundoff.truth import multistation as exact
from roundoff.truth.bound import range_lower_bounds

#: What the report samples: the first case at a family's fewest and most stations and
#: its first and last sweep value.
SAMPLE = (
    "the first case at each family's fewest and most stations and its first and last sweep value"
)


def bound_sample(family: str, dtype: str) -> dict[str, Any]:
    """The range truth of the sample (:data:`SAMPLE`) and the lower bound on each answer.

    Parameters
    ----------
    family : str
        A multi-station family of the shipped files.
    dtype : str
        The data dtype (float32 or float64).

    Returns
    -------
    dict
        family, data, tried, answered (by the range truth), confirmed (by the bound).
    """
    fam = load_multi_families()[family]
    tried = answered = confirmed = 0
    for n in sorted({min(fam.stations), max(fam.stations)}):
        for index in sorted({0, len(fam.values) - 1}):
            b = fam.generate(dtype, n, index, count=1)
            # A family whose anchors differ: the weighted objective, both ways.
            sigma = None if b.anchor_noise is None else b.station_sigma
            up, _ = exact.multilaterate(
                b.stations, b.ranges, objective="range", dtype=dtype, sigma=sigma
            ).to_float64()
            tried += 1
            if bool(np.isfinite(up[0]).all()):
                answered += 1
                w = None if sigma is None else station_weights(sigma, dtype)[0]
                weights = None if w is None else w.astype(np.float64)
                rg = b.ranges.astype(np.float64)
                res = range_lower_bounds(b.stations, rg, up, weights=weights)
                confirmed += int(res[0].confirmed)
    return {"family": family, "data": dtype, "tried": tried, "answered": answered,
            "confirmed": confirmed}  # fmt: skip
