"""Generators for the edges of the input space .

Shapes and scales the first families did not reach, each with its station
order shuffled per case (an evaluation must not depend on which station is
called p1): a far apex, mixed magnitudes, the ends of the floating-point
range (near overflow, subnormal spacing, all-subnormal), exact tangency and
exact degeneracy.
"""

from __future__ import annotations

import numpy as np

from roundoff.cases.geometry import (
    FloatArray,
    place_exact,
    random_rotations,
    random_signs,
    well_shaped_configs,
)
from roundoff.cases.registry import generator
from roundoff.core import portable
from roundoff.core.portable import uniform

#: Integer vectors (x, y) of integer length: the stations of the tangency family.
_PYTHAGOREAN = np.array(
    [
        (3, 4),
        (5, 12),
        (8, 15),
        (7, 24),
        (20, 21),
        (12, 35),
        (9, 40),
        (28, 45),
        (11, 60),
        (33, 56),
        (16, 63),
        (48, 55),
        (13, 84),
        (36, 77),
        (39, 80),
        (65, 72),
    ],
    dtype=np.float64,
)


def shuffle_stations(rng: np.random.Generator, stations: FloatArray) -> FloatArray:
    """The stations in a random order per case.

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    stations : ndarray, shape (N, 3, 3)

    Returns
    -------
    ndarray, shape (N, 3, 3)
    """
    perm = np.argsort(uniform(rng, size=stations.shape[:2]), axis=1)
    return np.take_along_axis(stations, perm[:, :, None], axis=1)


def _unit_vectors(rng: np.random.Generator, count: int) -> FloatArray:
    return portable.unit_vectors(rng, count)


@generator("far_apex", size=1.0)
def _far_apex(
    rng: np.random.Generator, value: float, count: int, *, size: float
) -> tuple[FloatArray, FloatArray]:
    """A station far from a short pair (a mast or satellite far away, two nearby
    stations): the pair of length ``size`` near the origin, the third station at
    ``value`` × size in a random direction, the point at 0.3–1 × sqrt(value) × size
    from the pair in a random direction (so the problem stays well conditioned
    relative to the coordinates' magnitude). Station order shuffled."""
    a = uniform(rng, -0.5, 0.5, (count, 3)) * size
    b = a + _unit_vectors(rng, count) * size * uniform(rng, 0.5, 1.0, (count, 1))
    far = _unit_vectors(rng, count) * size * value
    st = shuffle_stations(rng, np.stack([a, b, far], axis=1))
    reach = size * np.sqrt(value) * uniform(rng, 0.3, 1.0, (count, 1))
    pt = (a + b) / 2 + _unit_vectors(rng, count) * reach
    return st, pt


@generator("mixed_magnitudes")
def _mixed_magnitudes(
    rng: np.random.Generator, value: float, count: int
) -> tuple[FloatArray, FloatArray]:
    """Every coordinate of the stations and of the point log-uniform in
    10^(-value/2) .. 10^(value/2) with a random sign: the sweep value is the number
    of decades spanned."""

    def draw(shape: tuple[int, ...]) -> FloatArray:
        mag = portable.power(10.0, uniform(rng, -value / 2, value / 2, shape))
        return mag * np.where(uniform(rng, size=shape) < 0.5, -1.0, 1.0)

    return draw((count, 3, 3)), draw((count, 3))


def _normalised_configs(
    rng: np.random.Generator, count: int, min_angle: float
) -> tuple[FloatArray, FloatArray]:
    """Well-shaped configurations scaled so that every coordinate and range is below 1."""
    st, pt = well_shaped_configs(rng, count, min_angle, 0.0)
    st = shuffle_stations(rng, st)
    reach = np.maximum(
        np.abs(st).max(axis=(1, 2)),
        np.maximum(np.abs(pt).max(axis=1), portable.norm(st - pt[:, None, :], axis=2).max(1)),
    )
    k = -np.frexp(reach)[1]  # reach · 2^k in [0.5, 1): exact power-of-two scaling
    return np.ldexp(st, k[:, None, None]), np.ldexp(pt, k[:, None])


@generator("binary_scale", min_angle=25.0)
def _binary_scale(
    rng: np.random.Generator, value: float, count: int, *, min_angle: float
) -> tuple[FloatArray, FloatArray]:
    """Well-shaped configurations scaled so that the largest coordinate or range lies
    in [2^(value-1), 2^value): the ends of a dtype's range (2^127 and 2^1023 near
    overflow; 2^-130 or 2^-1050 all-subnormal). Station order shuffled."""
    st, pt = _normalised_configs(rng, count, min_angle)
    e = int(value)
    return np.ldexp(st, e), np.ldexp(pt, e)


@generator("tiny_spacing", offset_log2=-120.0, min_angle=25.0)
def _tiny_spacing(
    rng: np.random.Generator, value: float, count: int, *, offset_log2: float, min_angle: float
) -> tuple[FloatArray, FloatArray]:
    """Well-shaped configurations of size about 2^value placed 2^offset_log2 from the
    origin in a random direction: coordinates in the normal range, differences and
    ranges down in the subnormal one. Station order shuffled."""
    st, pt = _normalised_configs(rng, count, min_angle)
    e = int(value)
    off = _unit_vectors(rng, count) * float(portable.exp2(offset_log2))
    return np.ldexp(st, e) + off[:, None, :], np.ldexp(pt, e) + off


@generator("tangent", spread=1000.0)
def _tangent(
    rng: np.random.Generator, value: float, count: int, *, spread: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact tangency: integer stations at integer distances (Pythagorean vectors)
    from an integer point in their own plane, so D4 = 0 exactly, then every range
    moved by ``value`` ulps of the data dtype (-1: no real solution, +1: a real one
    of tiny height). Oriented by signed axis permutations and scaled by a power of
    two (both exact); station order shuffled."""
    st = np.empty((0, 3, 3))
    pts = np.empty((0, 3))
    while st.shape[0] < count:
        m = 2 * count + 8
        idx = rng.integers(0, len(_PYTHAGOREAN), (m, 3))
        vec = _PYTHAGOREAN[idx]
        swap = uniform(rng, size=(m, 3)) < 0.5
        vec = np.where(swap[:, :, None], vec[:, :, ::-1], vec)
        vec = vec * np.where(uniform(rng, size=(m, 3, 2)) < 0.5, -1.0, 1.0)
        cross = (vec[:, 1, 0] - vec[:, 0, 0]) * (vec[:, 2, 1] - vec[:, 0, 1]) - (
            vec[:, 1, 1] - vec[:, 0, 1]
        ) * (vec[:, 2, 0] - vec[:, 0, 0])
        keep = cross != 0
        p = np.round(uniform(rng, -spread, spread, (m, 3)))
        p[:, 2] = 0
        s = p[:, None, :] + np.concatenate([vec, np.zeros((m, 3, 1))], axis=2)
        st = np.concatenate([st, s[keep]])
        pts = np.concatenate([pts, p[keep]])
    st, pts = place_exact(rng, st[:count], pts[:count])
    k = rng.integers(-8, 9, count)
    st, pts = np.ldexp(st, k[:, None, None]), np.ldexp(pts, k[:, None])
    nudge = np.full((count, 3), value)
    return shuffle_stations(rng, st), pts, nudge


@generator("collinear", spread=100.0)
def _collinear(
    rng: np.random.Generator, value: float, count: int, *, spread: float
) -> tuple[FloatArray, FloatArray]:
    """Exactly degenerate stations: integer points on one line p1 + t d (integer
    direction d, integer t, some coincident), scaled by 2^value; the point off the
    line. Every method must say DEGENERATE_STATIONS. Station order shuffled."""
    d = rng.integers(-5, 6, (count, 3)).astype(np.float64)
    d[(d == 0).all(axis=1), 0] = 1.0
    t = rng.integers(-6, 7, (count, 3)).astype(np.float64)
    p1 = np.round(uniform(rng, -spread, spread, (count, 3)))
    st = p1[:, None, :] + t[:, :, None] * d[:, None, :]
    rot = random_rotations(rng, count)
    pt = (
        p1
        + portable.matvec(rot, np.full((count, 3), spread / 4)) * random_signs(rng, count)[:, None]
    )
    e = int(value)
    return np.ldexp(st, e), np.ldexp(pt, e)
