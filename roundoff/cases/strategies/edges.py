"""Strategies at the edges of the input space, drawn through the registered family
generators (:mod:`roundoff.cases.generators.edges`): far apex, mixed magnitudes, the
ends of the range, exact tangency, exact collinearity."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import strategies as st

from roundoff.cases.registry import get_generator
from roundoff.cases.strategies._shared import Case
from roundoff.core.dtypes import float_dtype
from roundoff.truth import exact_ranges, nudge


def _from_generator(name: str, value: float, seed: int, dtype: Any, **params: float) -> Case:
    """One case of a registered family generator (:mod:`roundoff.cases.generators.edges`),
    ranges the exact distances correctly rounded to ``dtype``."""
    dt = float_dtype(dtype, argument="dtype")
    spec = get_generator(name)
    made = spec.func(np.random.default_rng(seed), value, 1, **{**spec.defaults, **params})
    stations, points = made[0], made[1]
    ranges = exact_ranges(stations, points, np.zeros_like(points), dt)
    if len(made) == 3:
        ranges = nudge(ranges, made[2])
    with np.errstate(over="ignore"):
        return stations[0].astype(dt), ranges[0]


_seeds = st.integers(0, 2**32 - 1)


@st.composite
def far_apex(draw: st.DrawFn, *, dtype: Any = "float64") -> Case:
    """One station 10^4..10^14 times farther than the other two are apart, the point
    near the pair; station order shuffled.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    return _from_generator("far_apex", 10.0 ** draw(st.floats(4.0, 14.0)), draw(_seeds), dtype)


@st.composite
def mixed_magnitudes(draw: st.DrawFn, *, dtype: Any = "float64") -> Case:
    """Every coordinate log-uniform over up to 12 decades (1e-6..1e6), random signs.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    return _from_generator("mixed_magnitudes", draw(st.floats(1.0, 12.0)), draw(_seeds), dtype)


@st.composite
def range_ends(draw: st.DrawFn, *, dtype: Any = "float64") -> Case:
    """Well-shaped cases at the ends of the dtype's range: near overflow, all-subnormal,
    or normal coordinates 2^-120 (2^-1000) from the origin with subnormal spacing.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    dt = float_dtype(dtype, argument="dtype")
    info = np.finfo(dt)
    top, bottom = int(info.maxexp), int(info.minexp)  # 128 / 1024, -125 / -1021
    kind = draw(st.sampled_from(["overflow", "subnormal", "spacing"]))
    seed = draw(_seeds)
    if kind == "overflow":
        return _from_generator("binary_scale", draw(st.integers(top - 4, top)), seed, dt)
    if kind == "subnormal":
        value = draw(st.integers(bottom - info.nmant + 8, bottom - 1))
        return _from_generator("binary_scale", value, seed, dt)
    offset = bottom + 5 + (0 if dt == np.float32 else 16)
    value = draw(st.integers(bottom - info.nmant // 2, bottom - 2))
    return _from_generator("tiny_spacing", value, seed, dt, offset_log2=float(offset))


@st.composite
def exact_tangency(draw: st.DrawFn, *, dtype: Any = "float64") -> Case:
    """D4 = 0 exactly (integer Pythagorean stations around a point in their plane), then
    every range moved by -1, 0 or +1 ulp; station order shuffled.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    return _from_generator("tangent", float(draw(st.integers(-1, 1))), draw(_seeds), dtype)


@st.composite
def exact_collinear(draw: st.DrawFn, *, dtype: Any = "float64") -> Case:
    """Exactly collinear or coincident integer stations scaled by 2^k, in any order.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    return _from_generator("collinear", float(draw(st.integers(-30, 30))), draw(_seeds), dtype)
