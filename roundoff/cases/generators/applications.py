"""Geometries of two applications: an ultra-wideband room and aeronautical multilateration."""

from __future__ import annotations

import numpy as np

from roundoff.cases.geometry import MAX_ROUNDS, FloatArray
from roundoff.cases.registry import generator
from roundoff.core import portable
from roundoff.core.portable import uniform


@generator("uwb", room=10.0, ceiling=3.0, resolution=0.001)
def _uwb(
    rng: np.random.Generator,
    value: float,
    count: int,
    *,
    room: float,
    ceiling: float,
    resolution: float,
) -> tuple[FloatArray, FloatArray]:
    """Indoor UWB: three anchors near the ceiling of a room, 3–10 m apart, their
    coordinates surveyed to the millimetre (rounded to ``resolution``); tags at
    0–2 m height anywhere in the room."""
    st = np.empty((0, 3, 3))
    for _ in range(MAX_ROUNDS):
        if st.shape[0] >= count:
            break
        c = np.empty((2 * count + 8, 3, 3))
        c[:, :, :2] = uniform(rng, 0, room, (2 * count + 8, 3, 2))
        c[:, :, 2] = uniform(rng, ceiling - 0.5, ceiling, (2 * count + 8, 3))
        d = portable.norm(c[:, [1, 2, 2]] - c[:, [0, 0, 1]], axis=2)
        c = c[((d >= 3) & (d <= 10)).all(axis=1)]
        st = np.concatenate([st, c])
    if st.shape[0] < count:
        raise ValueError(f"room = {room}: anchors 3–10 m apart do not fit (too few found)")
    st = np.round(st[:count] / resolution) * resolution
    pts = np.stack(
        [uniform(rng, 0, room, count), uniform(rng, 0, room, count), uniform(rng, 0, 2, count)],
        axis=1,
    )
    return st, pts


@generator("aeronautical", baseline_min=20e3, baseline_max=60e3, distance=100e3)
def _aero(
    rng: np.random.Generator,
    value: float,
    count: int,
    *,
    baseline_min: float,
    baseline_max: float,
    distance: float,
) -> tuple[FloatArray, FloatArray]:
    """Long-baseline ranging (Manolakis' setting): ground stations tens of km apart
    (elevations 0–500 m), aircraft at ~100 km from them, 3–12 km altitude."""
    st = np.empty((0, 3, 3))
    for _ in range(MAX_ROUNDS):
        if st.shape[0] >= count:
            break
        m = 2 * count + 8
        ang = uniform(rng, 0, 2 * np.pi, (m, 3))
        rad = uniform(rng, baseline_min, baseline_max, (m, 3)) / np.sqrt(3)
        sin_a, cos_a = portable.sin_cos(ang)
        c = np.stack([rad * cos_a, rad * sin_a, uniform(rng, 0, 500, (m, 3))], axis=2)
        d = portable.norm(c[:, [1, 2, 2]] - c[:, [0, 0, 1]], axis=2)
        c = c[((d >= baseline_min) & (d <= baseline_max)).all(axis=1)]
        st = np.concatenate([st, c])
    if st.shape[0] < count:
        raise ValueError(
            f"baseline_min = {baseline_min}, baseline_max = {baseline_max}: too few station "
            "triangles with every baseline in range"
        )
    st = st[:count]
    bearing = uniform(rng, 0, 2 * np.pi, count)
    rho = distance * uniform(rng, 0.8, 1.2, count)
    sin_b, cos_b = portable.sin_cos(bearing)
    pts = np.stack([rho * cos_b, rho * sin_b, uniform(rng, 3e3, 12e3, count)], axis=1)
    return st, pts
