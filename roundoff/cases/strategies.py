"""Hypothesis strategies for near-degenerate trilateration inputs.

Each strategy draws ``(stations, ranges)``: numpy arrays of shape (3, 3) and
(3,) in the requested dtype, exactly the inputs :func:`roundoff.trilaterate`
and :func:`roundoff.truth.solve` take. They are meant for users' own test
suites as much as for ours::

    from hypothesis import given
    from roundoff.cases import strategies

    @given(strategies.near_plane(dtype="float32"))
    def test_my_solver_never_returns_nan(case):
        stations, ranges = case
        ...

Geometry is built in float64 (random orientation, position and scale), and
the ranges are the distances to a true point, rounded to the dtype; the
reference answer is then the exact solution of the rounded inputs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from hypothesis import strategies as st

from roundoff.cases.registry import get_generator
from roundoff.core.dtypes import float_dtype
from roundoff.truth import exact_ranges, nudge

Case = tuple[npt.NDArray[np.floating[Any]], npt.NDArray[np.floating[Any]]]


def _rotation(angles: tuple[float, float, float]) -> npt.NDArray[np.float64]:
    a, b, c = angles
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    return rz @ ry @ rx


_angles = st.tuples(*(st.floats(0, 2 * np.pi) for _ in range(3)))


def _finish(
    local_st: npt.NDArray[np.float64],
    local_pt: npt.NDArray[np.float64],
    angles: tuple[float, float, float],
    scale: float,
    offset: npt.NDArray[np.float64],
    dtype: Any,
) -> Case:
    dt = float_dtype(dtype, argument="dtype")
    rot = _rotation(angles)
    with np.errstate(over="ignore", invalid="ignore"):
        stations = (local_st @ rot.T) * scale + offset
        # Distances are rotation- and translation-invariant: take them locally, then scale
        # (so that they neither overflow nor lose the offset's digits).
        ranges = np.linalg.norm(local_st - local_pt, axis=1) * scale
        return stations.astype(dt), ranges.astype(dt)


def _scale(min_exp: float, max_exp: float) -> st.SearchStrategy[float]:
    return st.floats(min_exp, max_exp).map(lambda e: float(2.0**e))


def _offset(max_rel: float) -> st.SearchStrategy[npt.NDArray[np.float64]]:
    return st.tuples(*(st.floats(-max_rel, max_rel) for _ in range(3))).map(np.array)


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
    scale = draw(_scale(*scale_exponents))
    off = draw(_offset(max_offset)) * scale
    return _finish(tri, pt, draw(_angles), scale, off, dtype)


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
    scale = draw(_scale(*scale_exponents))
    return _finish(tri, pt, draw(_angles), scale, draw(_offset(max_offset)) * scale, dtype)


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
    scale = draw(_scale(-10.0, 10.0))
    return _finish(tri, pt, draw(_angles), scale, draw(_offset(10.0)) * scale, dtype)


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
    d = draw(_offset(1.0))
    norm = float(np.linalg.norm(d)) or 1.0
    off = d / norm * 10.0 ** draw(st.floats(0.0, max_log_offset))
    scale = draw(_scale(-10.0, 10.0))
    return _finish(tri, pt, draw(_angles), scale, off * scale, dtype)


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
    return _finish(tri, pt, draw(_angles), 2.0**exp, np.zeros(3), dtype)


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
    scale = draw(_scale(-10.0, 10.0))
    stations, ranges = _finish(tri, pt, draw(_angles), scale, np.zeros(3), "float64")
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


def any_case(dtype: Any = "float64") -> st.SearchStrategy[Case]:
    """Any of the strategies above.

    Parameters
    ----------
    dtype : float32 or float64
        The dtype of the drawn arrays.

    Returns
    -------
    hypothesis.strategies.SearchStrategy
        Of (stations (3, 3), ranges (3,)).
    """
    return st.one_of(
        thin_triangle(dtype=dtype),
        near_plane(dtype=dtype),
        both_singularities(dtype=dtype),
        far_from_origin(dtype=dtype),
        extreme_magnitudes(dtype=dtype),
        exact_degeneracy(dtype=dtype),
        inconsistent_ranges(dtype=dtype),
        far_apex(dtype=dtype),
        mixed_magnitudes(dtype=dtype),
        range_ends(dtype=dtype),
        exact_tangency(dtype=dtype),
        exact_collinear(dtype=dtype),
    )
