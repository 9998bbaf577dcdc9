"""The geometries of Thomas & Ros (2005), Figs. 4a and 4b: points over a grid of the plane."""

from __future__ import annotations

import numpy as np

from roundoff.cases.geometry import FloatArray, grid
from roundoff.cases.registry import generator
from roundoff.core import portable


@generator("paper_fig4a", radius=1000.0, height=8000.0, half_width=4000.0)
def _fig4a(
    rng: np.random.Generator,
    value: float,
    count: int,
    *,
    radius: float,
    height: float,
    half_width: float,
) -> tuple[FloatArray, FloatArray]:
    """Thomas & Ros Fig. 4(a): equilateral stations on a circle of radius 1000 in the
    XY plane, points on a grid of the square |x|, |y| ≤ 4000 at z = 8000."""
    ang = np.array([90.0, 210.0, 330.0]) * np.pi / 180
    st = np.zeros((count, 3, 3))
    sin_a, cos_a = portable.sin_cos(ang)
    st[:, :, 0] = radius * cos_a
    st[:, :, 1] = radius * sin_a
    x, y = grid(count, -half_width, half_width)
    return st, np.stack([x, y, np.full(count, height)], axis=1)


@generator("paper_fig4b", half_span=1000.0, offset_y=50.0, half_width=4000.0)
def _fig4b(
    rng: np.random.Generator,
    value: float,
    count: int,
    *,
    half_span: float,
    offset_y: float,
    half_width: float,
) -> tuple[FloatArray, FloatArray]:
    """Thomas & Ros Fig. 4(b): stations almost aligned along the X axis, (±1000, 0, 0)
    and (0, offset_y, 0) (offset_y is our choice), points on a grid of the base plane
    itself (z = 0), |x|, |y| ≤ 4000."""
    st = np.zeros((count, 3, 3))
    st[:, 0, 0] = -half_span
    st[:, 1, 0] = half_span
    st[:, 2, 1] = offset_y
    x, y = grid(count, -half_width, half_width)
    return st, np.stack([x, y, np.zeros(count)], axis=1)
