"""Geometries for more than three stations (:mod:`roundoff.cases.multistation`).

Each returns stations (count, n, 3), true points (count, 3) and the array's size
(count,), the length the range noise is relative to.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.core.portable import uniform

FloatArray = npt.NDArray[np.float64]
#: geometry(rng, value, count, n, **parameters) -> stations (count, n, 3), points
#: (count, 3), size (count,): the array's size that σ_r is relative to.
Geometry = Callable[..., tuple[FloatArray, FloatArray, FloatArray]]
GEOMETRIES: dict[str, Geometry] = {}


def geometry(name: str) -> Callable[[Geometry], Geometry]:
    """Register a multi-station geometry generator under a name.

    Parameters
    ----------
    name : str

    Returns
    -------
    callable
        The decorator.
    """

    def add(func: Geometry) -> Geometry:
        GEOMETRIES[name] = func
        return func

    return add


#: GPS orbit radius and the Earth's mean radius, metres.
GPS_ORBIT = 2.656e7
EARTH = 6.371e6


def _room_anchors(
    rng: np.random.Generator, count: int, n: int, room: float, height: float
) -> FloatArray:
    """Anchors on the walls of a room × room × height box, at varied heights."""
    st = np.empty((count, n, 3))
    wall = rng.integers(0, 4, (count, n))
    along = uniform(rng, 0, room, (count, n))
    st[..., 0] = np.select([wall == 0, wall == 1, wall == 2], [along, room, along], 0.0)
    st[..., 1] = np.select([wall == 0, wall == 1, wall == 2], [0.0, along, room], along)
    st[..., 2] = uniform(rng, 0.3, height - 0.1, (count, n))
    return st


def _tags(rng: np.random.Generator, count: int, room: float) -> FloatArray:
    return np.stack(
        [
            uniform(rng, 0.5, room - 0.5, count),
            uniform(rng, 0.5, room - 0.5, count),
            uniform(rng, 0.5, 2.0, count),
        ],
        axis=1,
    )


@geometry("room")
def _room(
    rng: np.random.Generator,
    value: float,
    count: int,
    n: int,
    *,
    room: float = 10.0,
    height: float = 3.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A UWB room: anchors on the walls at 0.3 m to the ceiling, tags at 0.5–2 m."""
    return _room_anchors(rng, count, n, room, height), _tags(rng, count, room), np.full(count, room)


@geometry("one_height")
def _one_height(
    rng: np.random.Generator,
    value: float,
    count: int,
    n: int,
    *,
    room: float = 10.0,
    height: float = 3.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Anchors mounted at one height ± value·room (value 0: exactly coplanar)."""
    st = _room_anchors(rng, count, n, room, height)
    st[..., 2] = height - 0.2 + value * room * uniform(rng, -1, 1, (count, n))
    return st, _tags(rng, count, room), np.full(count, room)


@geometry("lowered")
def _lowered(
    rng: np.random.Generator,
    value: float,
    count: int,
    n: int,
    *,
    room: float = 10.0,
    height: float = 3.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Anchors on a flat ceiling, one of them (a random one) value·room lower: the
    mounting error UWB and acoustic arrays have, where the side below or above the
    ceiling is decided by that one anchor alone."""
    st = _room_anchors(rng, count, n, room, height)
    st[..., 2] = height - 0.2
    which = rng.integers(0, n, count)
    st[np.arange(count), which, 2] -= value * room
    return st, _tags(rng, count, room), np.full(count, room)


@geometry("far")
def _far(
    rng: np.random.Generator,
    value: float,
    count: int,
    n: int,
    *,
    room: float = 10.0,
    height: float = 3.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The room translated by value·room along (1, 1, 1)/√3 from the origin."""
    shift = value * room / np.sqrt(3.0)
    st = _room_anchors(rng, count, n, room, height) + shift
    return st, _tags(rng, count, room) + shift, np.full(count, room)


@geometry("gnss")
def _gnss(
    rng: np.random.Generator, value: float, count: int, n: int, *, mask: float = 10.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Satellites on a sphere of radius 2.656e7 m above a receiver on the Earth's surface,
    at elevations above ``mask`` degrees; Earth-centred coordinates."""
    # sin(latitude) uniform (uniform over the sphere); cos from it, no arcsin needed.
    sin_lat = uniform(rng, -1, 1, count)
    cos_lat = np.sqrt((1.0 - sin_lat) * (1.0 + sin_lat))
    sin_lon, cos_lon = portable.sin_cos(uniform(rng, -np.pi, np.pi, count))
    up = np.stack([cos_lat * cos_lon, cos_lat * sin_lon, sin_lat], axis=1)
    rx = EARTH * up
    # Directions above the mask in the receiver's local frame, then to the orbit sphere.
    east = np.cross([0.0, 0.0, 1.0], up)
    east /= portable.norm(east)[:, None]
    north = np.cross(up, east)
    sin_el = uniform(rng, float(portable.sin(mask * (np.pi / 180.0))), 1.0, (count, n))
    cos_el = np.sqrt((1.0 - sin_el) * (1.0 + sin_el))
    sin_az, cos_az = portable.sin_cos(uniform(rng, 0, 2 * np.pi, (count, n)))
    d = (
        (cos_el * sin_az)[..., None] * east[:, None]
        + (cos_el * cos_az)[..., None] * north[:, None]
        + sin_el[..., None] * up[:, None]
    )
    # Distance t along d from the receiver to the orbit sphere: |rx + t d| = GPS_ORBIT.
    b = portable.dot(rx[:, None, :], d)
    t = -b + np.sqrt(b * b - EARTH * EARTH + GPS_ORBIT * GPS_ORBIT)
    st = rx[:, None, :] + t[..., None] * d
    return st, rx, np.full(count, GPS_ORBIT)


@geometry("line")
def _line(
    rng: np.random.Generator, value: float, count: int, n: int, *, room: float = 10.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Anchors along a line across the room, off it by value·room at most (near-collinear)."""
    st = np.zeros((count, n, 3))
    st[..., 0] = uniform(rng, 0, room, (count, n))
    st[..., 1:] = 2.0 + value * room * uniform(rng, -1, 1, (count, n, 2))
    return st, _tags(rng, count, room), np.full(count, room)
