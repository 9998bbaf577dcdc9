"""The first families: well-shaped, near the plane, needles, caps, both singularities, far and
large configurations, and feet near an edge (docs/cases.md)."""

from __future__ import annotations

import numpy as np

from roundoff.cases.geometry import (
    FloatArray,
    normalise,
    place,
    place_exact,
    points_near,
    points_over,
    random_signs,
    well_shaped_configs,
    well_shaped_triangles,
)
from roundoff.cases.registry import generator
from roundoff.core import portable
from roundoff.core.portable import uniform


@generator("generic", size=1.0, offset=0.0, min_angle=25.0)
def _generic(
    rng: np.random.Generator,
    value: float,
    count: int,
    *,
    size: float,
    offset: float,
    min_angle: float,
) -> tuple[FloatArray, FloatArray]:
    """Well-shaped station triangles (every angle ≥ min_angle degrees), the point at
    0.3–1 × size from the base plane, foot anywhere near the triangle; random
    orientation. The sweep value is unused (a single point)."""
    st, pt = well_shaped_configs(rng, count, min_angle, offset)
    return st * size, pt * size


@generator("near_plane", size=1.0, offset=0.0, min_angle=30.0)
def _near_plane(
    rng: np.random.Generator,
    value: float,
    count: int,
    *,
    size: float,
    offset: float,
    min_angle: float,
) -> tuple[FloatArray, FloatArray]:
    """Well-shaped stations; the point at relative height h/L = value (either side,
    exactly on the base plane for 0), foot inside the triangle's neighbourhood."""
    tri = well_shaped_triangles(rng, count, min_angle)
    h = np.full(count, value) * random_signs(rng, count)
    pts = points_over(rng, tri, h, 0.25)
    st, pt = place(rng, tri, pts, offset)
    return st * size, pt * size


@generator("needle", size=1.0, offset=0.0)
def _needle(
    rng: np.random.Generator, value: float, count: int, *, size: float, offset: float
) -> tuple[FloatArray, FloatArray]:
    """Near-collinear needles (Kahan): one edge much shorter than the two others.
    p3 sits at distance ε from p2 in a random direction; the sweep value is the
    relative area A/L² (L the longest edge) = ε sin φ / 2 up to a factor 1 + O(ε).
    Point 0.3–1 L off the plane."""
    phi = uniform(rng, np.pi / 6, 5 * np.pi / 6, count)
    sin_phi, cos_phi = portable.sin_cos(phi)
    eps = 2 * value / sin_phi
    tri = np.zeros((count, 3, 3))
    tri[:, 1, 0] = 1.0
    tri[:, 2, 0] = 1.0 + eps * cos_phi
    tri[:, 2, 1] = eps * sin_phi
    tri = normalise(tri)
    h = uniform(rng, 0.3, 1.0, count) * random_signs(rng, count)
    pts = points_near(rng, h, 0.75)
    st, pt = place(rng, tri, pts, offset)
    return st * size, pt * size


@generator("cap", size=1.0, offset=0.0)
def _cap(
    rng: np.random.Generator, value: float, count: int, *, size: float, offset: float
) -> tuple[FloatArray, FloatArray]:
    """Near-collinear caps (Kahan): one angle near 180°, p3 between p1 and p2 at
    height 2a above their line, so the relative area A/L² equals the sweep value a.
    Feet anywhere in [-0.75, 0.75]² around the centred triangle."""
    tri = np.zeros((count, 3, 3))
    tri[:, 1, 0] = 1.0
    tri[:, 2, 0] = uniform(rng, 0.2, 0.8, count)
    tri[:, 2, 1] = 2 * value
    tri = normalise(tri)
    h = uniform(rng, 0.3, 1.0, count) * random_signs(rng, count)
    pts = points_near(rng, h, 0.75)
    st, pt = place(rng, tri, pts, offset)
    return st * size, pt * size


@generator("both", size=1.0, offset=0.0)
def _both(
    rng: np.random.Generator, value: float, count: int, *, size: float, offset: float
) -> tuple[FloatArray, FloatArray]:
    """Both singularities at once: cap-shaped stations of relative area a and the
    point at relative height a (the sweep value) from the base plane. Oriented by
    signed axis permutations (exact), since rounding a rotated cap would move its
    plane by more than the height being studied."""
    tri = np.zeros((count, 3, 3))
    tri[:, 1, 0] = 1.0
    tri[:, 2, 0] = uniform(rng, 0.2, 0.8, count)
    tri[:, 2, 1] = 2 * value
    tri = normalise(tri)
    pts = points_near(rng, value * random_signs(rng, count), 0.5)
    st, pt = place_exact(rng, tri, pts)
    return st * size + offset, pt * size + offset


@generator("far", size=1.0, min_angle=25.0)
def _far(
    rng: np.random.Generator, value: float, count: int, *, size: float, min_angle: float
) -> tuple[FloatArray, FloatArray]:
    """Generic configurations translated by value × size in a random direction:
    the sweep value is the offset relative to the configuration's size."""
    st, pt = well_shaped_configs(rng, count, min_angle, value)
    return st * size, pt * size


@generator("large", min_angle=25.0)
def _large(
    rng: np.random.Generator, value: float, count: int, *, min_angle: float
) -> tuple[FloatArray, FloatArray]:
    """Generic configurations of size L = value (lengths 1e6–1e7 overflow the 6th
    powers of float32 evaluations)."""
    st, pt = well_shaped_configs(rng, count, min_angle, 0.0)
    return st * value, pt * value


@generator("foot_near_edge", size=1.0, offset=0.0, min_angle=30.0)
def _foot_near_edge(
    rng: np.random.Generator,
    value: float,
    count: int,
    *,
    size: float,
    offset: float,
    min_angle: float,
) -> tuple[FloatArray, FloatArray]:
    """Well-shaped stations; the foot point at relative distance δ (the sweep value)
    from the line p1 p2 or p1 p3 (B2 or B1 → 0), the point 0.3–1 L off the plane."""
    tri = well_shaped_triangles(rng, count, min_angle)
    p1, p2, p3 = tri[:, 0], tri[:, 1], tri[:, 2]
    use3 = uniform(rng, size=count) < 0.5
    other = np.where(use3[:, None], p3, p2)
    third = np.where(use3[:, None], p2, p3)
    t = uniform(rng, -0.5, 1.5, count)
    along = other - p1
    # Unit in-plane normal to the chosen line, pointing towards the third station.
    nrm = np.stack([-along[:, 1], along[:, 0], np.zeros(count)], axis=1)
    nrm /= portable.norm(nrm)[:, None]
    nrm *= np.sign(portable.dot(nrm, third - p1))[:, None]
    foot = p1 + t[:, None] * along + value * random_signs(rng, count)[:, None] * nrm
    foot[:, 2] = uniform(rng, 0.3, 1.0, count) * random_signs(rng, count)
    st, pt = place(rng, tri, foot, offset)
    return st * size, pt * size
