"""What the strategies share: the case type, random rotations, the final rounding."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from hypothesis import strategies as st

from roundoff.core.dtypes import float_dtype

Case = tuple[npt.NDArray[np.floating[Any]], npt.NDArray[np.floating[Any]]]


def rotation(angles: tuple[float, float, float]) -> npt.NDArray[np.float64]:
    a, b, c = angles
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    return rz @ ry @ rx


angles = st.tuples(*(st.floats(0, 2 * np.pi) for _ in range(3)))


def finish(
    local_st: npt.NDArray[np.float64],
    local_pt: npt.NDArray[np.float64],
    angles: tuple[float, float, float],
    scale: float,
    offset: npt.NDArray[np.float64],
    dtype: Any,
) -> Case:
    dt = float_dtype(dtype, argument="dtype")
    rot = rotation(angles)
    with np.errstate(over="ignore", invalid="ignore"):
        stations = (local_st @ rot.T) * scale + offset
        # Distances are rotation- and translation-invariant: take them locally, then scale
        # (so that they neither overflow nor lose the offset's digits).
        ranges = np.linalg.norm(local_st - local_pt, axis=1) * scale
        return stations.astype(dt), ranges.astype(dt)


def scales(min_exp: float, max_exp: float) -> st.SearchStrategy[float]:
    return st.floats(min_exp, max_exp).map(lambda e: float(2.0**e))


def offsets(max_rel: float) -> st.SearchStrategy[npt.NDArray[np.float64]]:
    return st.tuples(*(st.floats(-max_rel, max_rel) for _ in range(3))).map(np.array)
