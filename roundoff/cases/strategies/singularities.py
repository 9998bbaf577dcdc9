"""Strategies near the paper's two singularities and other hard geometry: thin
triangles, points near the base plane, both at once, far from the origin, extreme
magnitudes, exact degeneracy and inconsistent ranges."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import strategies as st

from roundoff.cases.strategies._shared import Case, angles, finish, offsets, scales
from roundoff.core.dtypes import float_dtype


@st.composite
def thin_triangle(
    draw: st.DrawFn,
    *,
    kind: str = "either",
    dtype: Any = "float64",
    min_log_area: float = -15.0,
    scale_exponents: tuple[float, float] = (-20.0, 20.0),
    height: tuple[float, float] = (0.2, 1.0),
    max_offset: float = 10.0,
) -> Case:
    """Nearly collinear stations: Kahan's needles (one short edge) or caps (one angle
    near 180°), at any scale, orientation and position.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.
    kind : {"needle", "cap", "either"}
    min_log_area : float
        Relative area 10^[min_log_area, -1].
    scale_exponents : tuple of float
        Scale 2^[lo, hi].
    height : tuple of float
        The point's relative height from the base plane.
    max_offset : float
        Translation, in sizes.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    k = draw(st.sampled_from(["needle", "cap"])) if kind == "either" else kind
    area = 10.0 ** draw(st.floats(min_log_area, -1.0))
    tri = np.zeros((3, 3))
    tri[1, 0] = 1.0
    if k == "needle":
        phi = draw(st.floats(np.pi / 6, 5 * np.pi / 6))
        eps = 2 * area / np.sin(phi)
        tri[2, :2] = [1 + eps * np.cos(phi), eps * np.sin(phi)]
    else:
        tri[2, :2] = [draw(st.floats(0.2, 0.8)), 2 * area]
    h = draw(st.floats(*height)) * draw(st.sampled_from([-1.0, 1.0]))
    pt = np.array([draw(st.floats(-0.75, 1.75)), draw(st.floats(-0.75, 0.75)), h])
    scale = draw(scales(*scale_exponents))
    off = draw(offsets(max_offset)) * scale
    return finish(tri, pt, draw(angles), scale, off, dtype)


@st.composite
def near_plane(
    draw: st.DrawFn,
    *,
    dtype: Any = "float64",
    min_log_height: float = -16.0,
    scale_exponents: tuple[float, float] = (-20.0, 20.0),
    max_offset: float = 10.0,
    exact_zero: bool = True,
) -> Case:
    """Well-shaped stations and the point close to (or on) their plane.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.
    min_log_height : float
        Relative height 10^[min_log_height, -1].
    scale_exponents : tuple of float
        Scale 2^[lo, hi].
    max_offset : float
        Translation, in sizes.
    exact_zero : bool
        Sometimes exactly on the plane.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    tri = np.array(
        [[0.0, 0, 0], [1, 0, 0], [draw(st.floats(0.2, 0.8)), draw(st.floats(0.5, 1.0)), 0]]
    )
    zero = exact_zero and draw(st.integers(0, 9)) == 0
    h = 0.0 if zero else 10.0 ** draw(st.floats(min_log_height, -1.0))
    h *= draw(st.sampled_from([-1.0, 1.0]))
    pt = np.array([draw(st.floats(-0.5, 1.5)), draw(st.floats(-0.5, 1.5)), h])
    scale = draw(scales(*scale_exponents))
    return finish(tri, pt, draw(angles), scale, draw(offsets(max_offset)) * scale, dtype)


@st.composite
def both_singularities(draw: st.DrawFn, *, dtype: Any = "float64", min_log: float = -15.0) -> Case:
    """Cap-shaped stations of relative area a and the point at relative height a.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.
    min_log : float
        a = 10^[min_log, -1]: both singularities at once.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    a = 10.0 ** draw(st.floats(min_log, -1.0))
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [draw(st.floats(0.2, 0.8)), 2 * a, 0]])
    pt = np.array([draw(st.floats(-0.5, 1.5)), draw(st.floats(-0.5, 0.5)), a])
    scale = draw(scales(-10.0, 10.0))
    return finish(tri, pt, draw(angles), scale, draw(offsets(10.0)) * scale, dtype)


@st.composite
def far_from_origin(
    draw: st.DrawFn, *, dtype: Any = "float64", max_log_offset: float = 8.0
) -> Case:
    """A well-shaped configuration translated far from the origin.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.
    max_log_offset : float
        Translation 10^[0, max_log_offset] sizes.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    tri = np.array(
        [[0.0, 0, 0], [1, 0, 0], [draw(st.floats(0.2, 0.8)), draw(st.floats(0.5, 1.0)), 0]]
    )
    pt = np.array(
        [draw(st.floats(-0.5, 1.5)), draw(st.floats(-0.5, 1.5)), draw(st.floats(0.3, 1.0))]
    )
    d = draw(offsets(1.0))
    norm = float(np.linalg.norm(d)) or 1.0
    off = d / norm * 10.0 ** draw(st.floats(0.0, max_log_offset))
    scale = draw(scales(-10.0, 10.0))
    return finish(tri, pt, draw(angles), scale, off * scale, dtype)


@st.composite
def extreme_magnitudes(draw: st.DrawFn, *, dtype: Any = "float64", which: str = "either") -> Case:
    """Generic shapes at magnitudes near the dtype's overflow or underflow.

    Parameters
    ----------
    draw : hypothesis draw function
        Supplied by ``@st.composite``.
    dtype : float32 or float64
        The dtype of the drawn arrays.
    which : {"large", "small", "either"}
        "large": 6th powers and beyond overflow; "small": squares and beyond underflow.

    Returns
    -------
    tuple of ndarray
        (stations (3, 3), ranges (3,)) in ``dtype``.
    """
    info = np.finfo(float_dtype(dtype, argument="dtype"))
    k = draw(st.sampled_from(["large", "small"])) if which == "either" else which
    max_exp = float(np.log2(info.max))
    min_exp = float(np.log2(info.tiny))
    exp = (
        draw(st.floats(max_exp / 6 - 2, max_exp - 4))
        if k == "large"
        else draw(st.floats(min_exp + 4, min_exp / 2 + 2))
    )
    tri = np.array(
        [[0.0, 0, 0], [1, 0, 0], [draw(st.floats(0.2, 0.8)), draw(st.floats(0.5, 1.0)), 0]]
    )
    pt = np.array(
        [draw(st.floats(-0.5, 1.5)), draw(st.floats(-0.5, 1.5)), draw(st.floats(0.3, 1.0))]
    )
    return finish(tri, pt, draw(angles), 2.0**exp, np.zeros(3), dtype)


@st.composite
def exact_degeneracy(draw: st.DrawFn, *, dtype: Any = "float64") -> Case:
    """Exactly degenerate inputs in small integers (exact in any dtype): collinear or
    coincident stations, a point exactly on the base plane with integral ranges, or
    zero ranges (the point is a station).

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
    kind = draw(st.sampled_from(["collinear", "coincident", "zero_height", "zero_range"]))
    ints = st.integers(-50, 50)
    p1 = np.array([draw(ints), draw(ints), draw(ints)], dtype=float)
    d = np.array([draw(ints), draw(ints), draw(ints)], dtype=float)
    if kind == "collinear":
        stations = np.stack([p1, p1 + d, p1 + draw(st.integers(-5, 5)) * d])
        ranges = np.array([draw(st.integers(0, 100)) for _ in range(3)], dtype=float)
    elif kind == "coincident":
        q = np.array([draw(ints), draw(ints), draw(ints)], dtype=float)
        stations = np.stack([p1, p1, q]) if draw(st.booleans()) else np.stack([p1, q, q])
        ranges = np.array([draw(st.integers(0, 100)) for _ in range(3)], dtype=float)
    elif kind == "zero_height":
        # The 3-4-5 layout in the z = 0 plane, shifted: the point lies on the base plane.
        stations = np.array([[0.0, 0, 0], [3, 0, 0], [0, -3, 0]]) + p1
        ranges = np.array([4.0, 5.0, 7.0])
    else:
        stations = np.array([[0.0, 0, 0], [4, 0, 0], [0, 4, 0]]) + p1
        i = draw(st.integers(0, 2))
        ranges = np.linalg.norm(stations - stations[i], axis=1)
    return stations.astype(dt), ranges.astype(dt)


@st.composite
def inconsistent_ranges(draw: st.DrawFn, *, dtype: Any = "float64") -> Case:
    """Well-shaped stations and ranges with no common point: from exactly tangent
    spheres, one range changed by a relative 10^[-12, 0] in the direction that makes
    the exact D4 negative.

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
    from roundoff.core.status import Status
    from roundoff.truth import solve

    dt = float_dtype(dtype, argument="dtype")
    tri = np.array(
        [[0.0, 0, 0], [1, 0, 0], [draw(st.floats(0.2, 0.8)), draw(st.floats(0.5, 1.0)), 0]]
    )
    pt = np.array([draw(st.floats(-0.5, 1.5)), draw(st.floats(-0.5, 1.5)), 0.0])
    scale = draw(scales(-10.0, 10.0))
    stations, ranges = finish(tri, pt, draw(angles), scale, np.zeros(3), "float64")
    i = draw(st.integers(0, 2))
    grow = 1.0 + 10.0 ** draw(st.floats(-12.0 if dt == np.float64 else -6.0, 0.0))
    options = []
    for factor in (grow, 1.0 / grow):
        r = ranges.copy()
        r[i] *= factor
        options.append((stations.astype(dt), r.astype(dt)))
    # The exact status of the rounded inputs decides which direction is inconsistent.
    status = solve(np.stack([o[0] for o in options]), np.stack([o[1] for o in options]), dtype=dt)
    good = [o for o, s in zip(options, status.status, strict=True) if s == Status.NO_REAL_SOLUTION]
    from hypothesis import assume

    assume(good)
    return good[0]
