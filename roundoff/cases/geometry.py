"""Geometry the generators share: random orientations, well-shaped triangles,
points over or near a triangle's plane. Everything float64, seeded by ``rng``.

Only :mod:`roundoff.core.portable` arithmetic is used (no LAPACK, BLAS or numpy
transcendental functions), so a seed gives the same cases on every machine.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.core.portable import uniform

#: Geometry is built in float64 (rounded to a data dtype only by the ranges).
FloatArray = npt.NDArray[np.float64]

#: Rounds of rejection sampling before a generator gives up, naming its parameter.
MAX_ROUNDS = 200


def random_rotations(rng: np.random.Generator, count: int) -> FloatArray:
    """Uniformly random rotation matrices, from integer quaternions
    (:func:`roundoff.core.portable.rotations`: exactly orthogonal before each entry's
    one rounding).

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    count : int

    Returns
    -------
    ndarray, shape (count, 3, 3)
    """
    return portable.rotations(rng, count)


def place(
    rng: np.random.Generator, local_stations: FloatArray, local_points: FloatArray, offset: float
) -> tuple[FloatArray, FloatArray]:
    """Rotate configurations randomly, then translate them along a random direction.

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    local_stations : ndarray, shape (N, 3, 3)
    local_points : ndarray, shape (N, 3)
    offset : float
        Length of the translation.

    Returns
    -------
    tuple of ndarray
        The placed stations (N, 3, 3) and points (N, 3).
    """
    count = local_stations.shape[0]
    rot = random_rotations(rng, count)
    st = portable.matvec(rot[:, None, :, :], local_stations)
    pt = portable.matvec(rot, local_points)
    if offset:
        d = portable.unit_vectors(rng, count) * offset
        st = st + d[:, None, :]
        pt = pt + d
    return st, pt


def place_exact(
    rng: np.random.Generator, local_stations: FloatArray, local_points: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Orient configurations by a random signed permutation of the axes.

    Exact: the base plane stays a coordinate plane and the heights stay exactly as
    built.

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    local_stations : ndarray, shape (N, 3, 3)
    local_points : ndarray, shape (N, 3)

    Returns
    -------
    tuple of ndarray
        The placed stations (N, 3, 3) and points (N, 3).
    """
    count = local_stations.shape[0]
    perm = np.argsort(uniform(rng, size=(count, 3)), axis=1)
    sign = np.where(uniform(rng, size=(count, 3)) < 0.5, -1.0, 1.0)
    st = np.take_along_axis(local_stations, perm[:, None, :], axis=2) * sign[:, None, :]
    pt = np.take_along_axis(local_points, perm, axis=1) * sign
    return st, pt


def well_shaped_triangles(rng: np.random.Generator, count: int, min_angle_deg: float) -> FloatArray:
    """Triangles with every angle at least ``min_angle_deg``, by rejection.

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    count : int
    min_angle_deg : float
        Strictly between 0 and 60 (ValueError otherwise, or when too few are found).

    Returns
    -------
    ndarray, shape (count, 3, 3)
        In the z = 0 plane, longest edge 1, centred at 0.
    """
    if not 0 < min_angle_deg < 60:
        raise ValueError(
            f"min_angle must lie strictly between 0 and 60 degrees, got {min_angle_deg}"
        )
    cos_min = float(portable.cos(min_angle_deg * (np.pi / 180.0)))
    out = np.empty((0, 3, 3))
    for _ in range(MAX_ROUNDS):
        if out.shape[0] >= count:
            break
        t = np.zeros((2 * count + 8, 3, 3))
        t[:, :, :2] = uniform(rng, -0.5, 0.5, size=(2 * count + 8, 3, 2))
        e = [t[:, (i + 1) % 3] - t[:, i] for i in range(3)]
        # Every angle ≥ min_angle ⇔ every angle's cosine ≤ cos(min_angle).
        cosines = []
        for i in range(3):
            a, b = -e[(i - 1) % 3], e[i]
            cosines.append(portable.dot(a, b) / (portable.norm(a) * portable.norm(b)))
        good = np.max(cosines, axis=0) <= cos_min
        t = t[good]
        longest = np.max([portable.norm(x) for x in e], axis=0)[good]
        t = (t - t.mean(axis=1, keepdims=True)) / longest[:, None, None]
        out = np.concatenate([out, t])
    if out.shape[0] < count:
        raise ValueError(f"min_angle = {min_angle_deg}: too few triangles that well shaped")
    return out[:count]


def points_over(
    rng: np.random.Generator, triangles: FloatArray, heights: FloatArray, spread: float
) -> FloatArray:
    """Points at signed heights above foot points around the triangles.

    Foot q = p1 + a v1 + b v2 with a, b uniform in [-spread, 1 + spread]; the
    triangles lie in z = 0, so the height is the z coordinate.

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    triangles : ndarray, shape (N, 3, 3)
    heights : ndarray, shape (N,)
    spread : float

    Returns
    -------
    ndarray, shape (N, 3)
    """
    count = triangles.shape[0]
    a = np.asarray(uniform(rng, -spread, 1 + spread, size=count))
    b = np.asarray(uniform(rng, -spread, 1 + spread, size=count))
    p1, p2, p3 = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    q = p1 + a[:, None] * (p2 - p1) + b[:, None] * (p3 - p1)
    q[:, 2] = heights
    return q


def points_near(rng: np.random.Generator, heights: FloatArray, half_width: float) -> FloatArray:
    """Points at signed heights above feet uniform in [-w, w]² of the z = 0 plane.

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    heights : ndarray, shape (N,)
    half_width : float
        w.

    Returns
    -------
    ndarray, shape (N, 3)
    """
    count = heights.shape[0]
    xy = uniform(rng, -half_width, half_width, (count, 2))
    return np.concatenate([xy, heights[:, None]], axis=1)


def random_signs(rng: np.random.Generator, count: int) -> FloatArray:
    """Random signs ±1.

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    count : int

    Returns
    -------
    ndarray, shape (count,)
    """
    return np.where(uniform(rng, size=count) < 0.5, -1.0, 1.0)


def well_shaped_configs(
    rng: np.random.Generator, count: int, min_angle: float, offset: float
) -> tuple[FloatArray, FloatArray]:
    """Well-shaped triangles with points 0.3–1 L off the plane, placed randomly.

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    count : int
    min_angle : float
        Degrees (see :func:`well_shaped_triangles`).
    offset : float
        Translation length (see :func:`place`).

    Returns
    -------
    tuple of ndarray
        Stations (count, 3, 3) and points (count, 3).
    """
    tri = well_shaped_triangles(rng, count, min_angle)
    h = uniform(rng, 0.3, 1.0, size=count) * random_signs(rng, count)
    pts = points_over(rng, tri, h, 0.5)
    return place(rng, tri, pts, offset)


def normalise(tri: FloatArray) -> FloatArray:
    """Centre triangles at the origin and scale the longest edge to 1.

    Parameters
    ----------
    tri : ndarray, shape (N, 3, 3)

    Returns
    -------
    ndarray, shape (N, 3, 3)
    """
    e = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], tri[:, 2] - tri[:, 1]], axis=1)
    longest = portable.norm(e, axis=2).max(axis=1)
    return (tri - tri.mean(axis=1, keepdims=True)) / longest[:, None, None]


def grid(count: int, lo: float, hi: float) -> tuple[FloatArray, FloatArray]:
    """The first nodes of a square grid, row by row.

    Parameters
    ----------
    count : int
    lo, hi : float
        The grid covers [lo, hi]².

    Returns
    -------
    tuple of ndarray
        x and y, (count,) each.
    """
    side = max(int(np.ceil(np.sqrt(count))), 1)
    axis = np.linspace(lo, hi, side) if side > 1 else np.array([(lo + hi) / 2])
    gx, gy = np.meshgrid(axis, axis)
    return gx.ravel()[:count], gy.ravel()[:count]


def sub_ulp(rng: np.random.Generator, points: FloatArray) -> FloatArray:
    """A random offset below half an ulp of each coordinate (hi + lo is no float64).

    Parameters
    ----------
    rng : numpy.random.Generator
        The seeded generator of the block.
    points : ndarray, shape (N, 3)

    Returns
    -------
    ndarray, shape (N, 3)
    """
    ulp = np.spacing(np.abs(points))
    return uniform(rng, -0.5, 0.5, size=points.shape) * ulp
