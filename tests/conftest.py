"""Shared fixtures: seeded generic batches with their exact truth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from roundoff import cases, truth


@dataclass(frozen=True)
class Reference:
    stations: np.ndarray[Any, Any]  # rounded to dtype
    ranges: np.ndarray[Any, Any]
    exact: truth.ExactSolution
    dtype: str


def reference(family: str, dtype: str, instances: int) -> Reference:
    batch = cases.load_families()[family].generate(dtype, instances=instances)
    st = batch.stations.astype(dtype)
    return Reference(st, batch.ranges, truth.solve(st, batch.ranges, dtype=dtype), dtype)


@pytest.fixture(scope="session", params=["float32", "float64"])
def generic(request: pytest.FixtureRequest) -> Reference:
    return reference("generic", request.param, 3000)


@pytest.fixture(scope="session")
def generic32() -> Reference:
    return reference("generic", "float32", 3000)
