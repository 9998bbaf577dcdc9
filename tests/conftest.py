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


# Hypothesis: reproducible in CI (derandomized, no deadline: the exact truth is
# slow on its first call), randomized locally with HYPOTHESIS_PROFILE=dev.
# Counterexamples found are kept as explicit @example cases in the tests.
import os  # noqa: E402

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.register_profile(
    "dev", deadline=None, max_examples=300, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
