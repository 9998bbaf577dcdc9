"""Geometry the generators share: random orientations, well-shaped triangles,
points over or near a triangle's plane. Everything float64, seeded by ``rng``."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: Geometry is built in float64 (rounded to a data dtype only by the ranges).
FloatArray = npt.NDArray[np.float64]

#: Rounds of rejection sampling before a generator gives up, naming its parameter.
MAX_ROUNDS = 200


def random_rotations(rng: np.random.Generator, count: int) -> FloatArray:
    """(count, 3, 3) uniformly random rotation matrices (QR of Gaussians)."""
    q, r = np.linalg.qr(rng.normal(size=(count, 3, 3)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    det = np.linalg.det(q)
    q[:, :, 0] *= det[:, None]
    return q


def place(
    rng: np.random.Generator, local_stations: FloatArray, local_points: FloatArray, offset: float
) -> tuple[FloatArray, FloatArray]:
    """Rotate configurations randomly, then translate by ``offset`` along a random direction."""
    count = local_stations.shape[0]
    rot = random_rotations(rng, count)
    st = np.einsum("nij,nkj->nki", rot, local_stations)
    pt = np.einsum("nij,nj->ni", rot, local_points)
    if offset:
        d = rng.normal(size=(count, 3))
        d = d / np.linalg.norm(d, axis=1, keepdims=True) * offset
        st = st + d[:, None, :]
        pt = pt + d
    return st, pt


def place_exact(
    rng: np.random.Generator, local_stations: FloatArray, local_points: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Orient configurations by a random signed permutation of the axes: exact, so the
    base plane stays a coordinate plane and the heights stay exactly as built."""
    count = local_stations.shape[0]
    perm = np.argsort(rng.uniform(size=(count, 3)), axis=1)
    sign = np.where(rng.uniform(size=(count, 3)) < 0.5, -1.0, 1.0)
    st = np.take_along_axis(local_stations, perm[:, None, :], axis=2) * sign[:, None, :]
    pt = np.take_along_axis(local_points, perm, axis=1) * sign
    return st, pt


def well_shaped_triangles(rng: np.random.Generator, count: int, min_angle_deg: float) -> FloatArray:
    """(count, 3, 3) triangles in the z = 0 plane, longest edge ~1, centred at 0."""
    if not 0 < min_angle_deg < 60:
        raise ValueError(
            f"min_angle must lie strictly between 0 and 60 degrees, got {min_angle_deg}"
        )
    out = np.empty((0, 3, 3))
    for _ in range(MAX_ROUNDS):
        if out.shape[0] >= count:
            break
        t = np.zeros((2 * count + 8, 3, 3))
        t[:, :, :2] = rng.uniform(-0.5, 0.5, size=(2 * count + 8, 3, 2))
        e = [t[:, (i + 1) % 3] - t[:, i] for i in range(3)]
        ang = []
        for i in range(3):
            a, b = -e[(i - 1) % 3], e[i]
            c = np.einsum("ij,ij->i", a, b) / (
                np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
            )
            ang.append(np.degrees(np.arccos(np.clip(c, -1, 1))))
        good = np.min(ang, axis=0) >= min_angle_deg
        t = t[good]
        longest = np.max([np.linalg.norm(x, axis=1) for x in e], axis=0)[good]
        t = (t - t.mean(axis=1, keepdims=True)) / longest[:, None, None]
        out = np.concatenate([out, t])
    if out.shape[0] < count:
        raise ValueError(f"min_angle = {min_angle_deg}: too few triangles that well shaped")
    return out[:count]


def points_over(
    rng: np.random.Generator, triangles: FloatArray, heights: FloatArray, spread: float
) -> FloatArray:
    """Points at signed height ``heights`` above foot points around the triangles.

    Foot q = p1 + a v1 + b v2 with a, b uniform in [-spread, 1 + spread] —
    triangles lie in z = 0, so the height is the z coordinate.
    """
    count = triangles.shape[0]
    a = np.asarray(rng.uniform(-spread, 1 + spread, size=count))
    b = np.asarray(rng.uniform(-spread, 1 + spread, size=count))
    p1, p2, p3 = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    q = p1 + a[:, None] * (p2 - p1) + b[:, None] * (p3 - p1)
    q[:, 2] = heights
    return q


def points_near(rng: np.random.Generator, heights: FloatArray, half_width: float) -> FloatArray:
    """Points at signed ``heights`` above feet uniform in [-w, w]² of the z = 0 plane."""
    count = heights.shape[0]
    xy = rng.uniform(-half_width, half_width, (count, 2))
    return np.concatenate([xy, heights[:, None]], axis=1)


def random_signs(rng: np.random.Generator, count: int) -> FloatArray:
    return np.where(rng.uniform(size=count) < 0.5, -1.0, 1.0)


def well_shaped_configs(
    rng: np.random.Generator, count: int, min_angle: float, offset: float
) -> tuple[FloatArray, FloatArray]:
    """Well-shaped triangles, points 0.3–1 L off the plane, random orientation and offset."""
    tri = well_shaped_triangles(rng, count, min_angle)
    h = rng.uniform(0.3, 1.0, size=count) * random_signs(rng, count)
    pts = points_over(rng, tri, h, 0.5)
    return place(rng, tri, pts, offset)


def normalise(tri: FloatArray) -> FloatArray:
    """Centre triangles at the origin and scale the longest edge to 1."""
    e = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], tri[:, 2] - tri[:, 1]], axis=1)
    longest = np.linalg.norm(e, axis=2).max(axis=1)
    return (tri - tri.mean(axis=1, keepdims=True)) / longest[:, None, None]


def grid(count: int, lo: float, hi: float) -> tuple[FloatArray, FloatArray]:
    """The first ``count`` nodes of a square grid over [lo, hi]² (row by row)."""
    side = max(int(np.ceil(np.sqrt(count))), 1)
    axis = np.linspace(lo, hi, side) if side > 1 else np.array([(lo + hi) / 2])
    gx, gy = np.meshgrid(axis, axis)
    return gx.ravel()[:count], gy.ravel()[:count]


def sub_ulp(rng: np.random.Generator, points: FloatArray) -> FloatArray:
    """A random offset below half an ulp of each coordinate: hi + lo is no float64."""
    ulp = np.spacing(np.abs(points))
    return rng.uniform(-0.5, 0.5, size=points.shape) * ulp
