"""Benchmark inputs: 10⁶ generic cases (well-shaped stations, point off the plane)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

N = 1_000_000


def generic_inputs(n: int, seed: int = 0) -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    rng = np.random.default_rng(seed)
    st = np.zeros((n, 3, 3))
    st[:, 1, 0] = rng.uniform(0.8, 1.2, n)
    st[:, 2, :2] = rng.uniform(0.2, 0.8, (n, 2))
    st += rng.uniform(-0.1, 0.1, (n, 3, 3))
    pt = rng.uniform(0.0, 1.0, (n, 3)) + [0, 0, 0.5]
    return st, np.linalg.norm(st - pt[:, None, :], axis=2)


@pytest.fixture(scope="session")
def million() -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    return generic_inputs(N)
