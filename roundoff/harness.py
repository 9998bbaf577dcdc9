"""Measuring evaluations against the exact truth on generated cases.

Pure computation: returns arrays, writes nothing.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.api import trilaterate
from roundoff.cases import CaseBatch, Family
from roundoff.dtypes import float_dtype, precision_label
from roundoff.methods import method_names
from roundoff.metrics import bits_lost, bits_of_error, error_in_units
from roundoff.truth import ExactSolution, solve

#: The three precision schemes: (label, data dtype, compute dtype).
PRECISIONS: dict[str, tuple[str, str]] = {
    "float32": ("float32", "float32"),
    "float64": ("float64", "float64"),
    "mixed": ("float32", "float64"),
}


@dataclass(frozen=True)
class Measurement:
    """Per-case measurements of one method at one precision on one batch (arrays (N,))."""

    family: str
    method: str
    precision: str
    parameter: str
    values: npt.NDArray[np.float64]
    e_u: npt.NDArray[np.float64]
    bits_lost: npt.NDArray[np.float64]
    bits_of_error: npt.NDArray[np.float64]
    status: npt.NDArray[np.uint8]
    truth_status: npt.NDArray[np.uint8]


def measure(
    batch: CaseBatch,
    truth: ExactSolution,
    method: str,
    dtype: Any,
    compute_dtype: Any,
) -> Measurement:
    """Evaluate ``method`` on ``batch`` (ranges already in ``dtype``) and measure it."""
    dt = float_dtype(dtype, argument="dtype")
    stations = batch.stations.astype(dt)
    sol = trilaterate(stations, batch.ranges, method=method, dtype=dt, compute_dtype=compute_dtype)
    e_u = error_in_units(sol, truth, stations)
    return Measurement(
        batch.family,
        method,
        precision_label(dt, compute_dtype),
        batch.parameter,
        batch.values,
        e_u,
        bits_lost(e_u),
        bits_of_error(sol, truth),
        sol.status,
        truth.status,
    )


def measure_family(
    family: Family,
    methods: Iterable[str] | None = None,
    precisions: Iterable[str] = tuple(PRECISIONS),
    instances: int | None = None,
) -> list[Measurement]:
    """Every method × precision on one family; the truth is computed once per data dtype."""
    names = list(method_names() if methods is None else methods)
    out: list[Measurement] = []
    cache: dict[str, tuple[CaseBatch, ExactSolution]] = {}
    for label in precisions:
        dtype, compute = PRECISIONS[label]
        if dtype not in cache:
            batch = family.generate(dtype, instances=instances)
            cache[dtype] = (batch, solve(batch.stations, batch.ranges, dtype=dtype))
        batch, truth = cache[dtype]
        for name in names:
            out.append(measure(batch, truth, name, dtype, compute))
    return out
