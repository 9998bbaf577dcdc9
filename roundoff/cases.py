"""Case families: named, seeded generators of (stations, ranges) batches (DESIGN §8).

A family is described by a TOML file in ``cases/`` (name, description,
generator, parameters, sweep, instances per sweep point, seed) and generated
by a function registered here under the generator's name; a family file
never contains code. Each case's true point is chosen first, as a double-
double (not a float of any working dtype), its ranges are the exact
distances correctly rounded to the working dtype, and the reference answer is
the exact solution of the rounded inputs (:mod:`roundoff.truth`).
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt
from mpmath import libmp

from roundoff.dtypes import float_dtype
from roundoff.dyadic import scaled_integers

FloatArray = npt.NDArray[np.float64]

#: Cases per independently seeded block (the unit of work of a sweep).
BLOCK = 500
#: Limits a family file may not exceed (a typo must not allocate until killed).
MAX_INSTANCES = 1_000_000
MAX_SWEEP_VALUES = 1_000
#: Rounds of rejection sampling before a generator gives up, naming its parameter.
MAX_ROUNDS = 200
#: A family name is a file-name-safe identifier (it names result blocks on disk).
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")

#: A generator returns (stations, points) — or (stations, points, nudges) for an exact
#: construction whose ranges are then moved by ``nudges`` (N, 3) ulps of the data dtype.
Generator = Callable[..., tuple[FloatArray, ...]]


@dataclass(frozen=True)
class GeneratorSpec:
    """A registered generator and the parameters it accepts (with defaults)."""

    name: str
    func: Generator
    defaults: dict[str, float]
    doc: str


_GENERATORS: dict[str, GeneratorSpec] = {}


def generator(name: str, **defaults: float) -> Callable[[Generator], Generator]:
    """Register ``func(rng, value, count, **params) -> (stations, points)``.

    stations: (count, 3, 3) float64, points: (count, 3) float64; ``value`` is
    the family's sweep value for this batch.
    """

    def decorate(func: Generator) -> Generator:
        _GENERATORS[name] = GeneratorSpec(name, func, dict(defaults), (func.__doc__ or "").strip())
        return func

    return decorate


def generator_names() -> list[str]:
    """Names of the registered generators."""
    return list(_GENERATORS)


# ---------------------------------------------------------------- geometry helpers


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


def _signs(rng: np.random.Generator, count: int) -> FloatArray:
    return np.where(rng.uniform(size=count) < 0.5, -1.0, 1.0)


# ---------------------------------------------------------------- generators


def _well_shaped_configs(
    rng: np.random.Generator, count: int, min_angle: float, offset: float
) -> tuple[FloatArray, FloatArray]:
    """Well-shaped triangles, points 0.3–1 L off the plane, random orientation and offset."""
    tri = well_shaped_triangles(rng, count, min_angle)
    h = rng.uniform(0.3, 1.0, size=count) * _signs(rng, count)
    pts = points_over(rng, tri, h, 0.5)
    return place(rng, tri, pts, offset)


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
    st, pt = _well_shaped_configs(rng, count, min_angle, offset)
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
    h = np.full(count, value) * _signs(rng, count)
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
    phi = rng.uniform(np.pi / 6, 5 * np.pi / 6, count)
    eps = 2 * value / np.sin(phi)
    tri = np.zeros((count, 3, 3))
    tri[:, 1, 0] = 1.0
    tri[:, 2, 0] = 1.0 + eps * np.cos(phi)
    tri[:, 2, 1] = eps * np.sin(phi)
    tri = _normalise(tri)
    h = rng.uniform(0.3, 1.0, count) * _signs(rng, count)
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
    tri[:, 2, 0] = rng.uniform(0.2, 0.8, count)
    tri[:, 2, 1] = 2 * value
    tri = _normalise(tri)
    h = rng.uniform(0.3, 1.0, count) * _signs(rng, count)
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
    tri[:, 2, 0] = rng.uniform(0.2, 0.8, count)
    tri[:, 2, 1] = 2 * value
    tri = _normalise(tri)
    pts = points_near(rng, value * _signs(rng, count), 0.5)
    st, pt = place_exact(rng, tri, pts)
    return st * size + offset, pt * size + offset


@generator("far", size=1.0, min_angle=25.0)
def _far(
    rng: np.random.Generator, value: float, count: int, *, size: float, min_angle: float
) -> tuple[FloatArray, FloatArray]:
    """Generic configurations translated by value × size in a random direction:
    the sweep value is the offset relative to the configuration's size."""
    st, pt = _well_shaped_configs(rng, count, min_angle, value)
    return st * size, pt * size


@generator("large", min_angle=25.0)
def _large(
    rng: np.random.Generator, value: float, count: int, *, min_angle: float
) -> tuple[FloatArray, FloatArray]:
    """Generic configurations of size L = value (lengths 1e6–1e7 overflow the 6th
    powers of float32 evaluations)."""
    st, pt = _well_shaped_configs(rng, count, min_angle, 0.0)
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
    use3 = rng.uniform(size=count) < 0.5
    other = np.where(use3[:, None], p3, p2)
    third = np.where(use3[:, None], p2, p3)
    t = rng.uniform(-0.5, 1.5, count)
    along = other - p1
    # Unit in-plane normal to the chosen line, pointing towards the third station.
    nrm = np.stack([-along[:, 1], along[:, 0], np.zeros(count)], axis=1)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm *= np.sign(np.einsum("ij,ij->i", nrm, third - p1))[:, None]
    foot = p1 + t[:, None] * along + value * _signs(rng, count)[:, None] * nrm
    foot[:, 2] = rng.uniform(0.3, 1.0, count) * _signs(rng, count)
    st, pt = place(rng, tri, foot, offset)
    return st * size, pt * size


def _grid(count: int, lo: float, hi: float) -> tuple[FloatArray, FloatArray]:
    """The first ``count`` nodes of a square grid over [lo, hi]² (row by row)."""
    side = max(int(np.ceil(np.sqrt(count))), 1)
    axis = np.linspace(lo, hi, side) if side > 1 else np.array([(lo + hi) / 2])
    gx, gy = np.meshgrid(axis, axis)
    return gx.ravel()[:count], gy.ravel()[:count]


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
    st[:, :, 0] = radius * np.cos(ang)
    st[:, :, 1] = radius * np.sin(ang)
    x, y = _grid(count, -half_width, half_width)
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
    x, y = _grid(count, -half_width, half_width)
    return st, np.stack([x, y, np.zeros(count)], axis=1)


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
        c[:, :, :2] = rng.uniform(0, room, (2 * count + 8, 3, 2))
        c[:, :, 2] = rng.uniform(ceiling - 0.5, ceiling, (2 * count + 8, 3))
        d = np.linalg.norm(c[:, [1, 2, 2]] - c[:, [0, 0, 1]], axis=2)
        c = c[((d >= 3) & (d <= 10)).all(axis=1)]
        st = np.concatenate([st, c])
    if st.shape[0] < count:
        raise ValueError(f"room = {room}: anchors 3–10 m apart do not fit (too few found)")
    st = np.round(st[:count] / resolution) * resolution
    pts = np.stack(
        [rng.uniform(0, room, count), rng.uniform(0, room, count), rng.uniform(0, 2, count)],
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
        ang = rng.uniform(0, 2 * np.pi, (m, 3))
        rad = rng.uniform(baseline_min, baseline_max, (m, 3)) / np.sqrt(3)
        c = np.stack([rad * np.cos(ang), rad * np.sin(ang), rng.uniform(0, 500, (m, 3))], axis=2)
        d = np.linalg.norm(c[:, [1, 2, 2]] - c[:, [0, 0, 1]], axis=2)
        c = c[((d >= baseline_min) & (d <= baseline_max)).all(axis=1)]
        st = np.concatenate([st, c])
    if st.shape[0] < count:
        raise ValueError(
            f"baseline_min = {baseline_min}, baseline_max = {baseline_max}: too few station "
            "triangles with every baseline in range"
        )
    st = st[:count]
    bearing = rng.uniform(0, 2 * np.pi, count)
    rho = distance * rng.uniform(0.8, 1.2, count)
    pts = np.stack(
        [rho * np.cos(bearing), rho * np.sin(bearing), rng.uniform(3e3, 12e3, count)], axis=1
    )
    return st, pts


def _normalise(tri: FloatArray) -> FloatArray:
    """Centre triangles at the origin and scale the longest edge to 1."""
    e = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], tri[:, 2] - tri[:, 1]], axis=1)
    longest = np.linalg.norm(e, axis=2).max(axis=1)
    return (tri - tri.mean(axis=1, keepdims=True)) / longest[:, None, None]


# ---------------------------------------------------------------- exact ranges


def _sub_ulp(rng: np.random.Generator, points: FloatArray) -> FloatArray:
    """A random offset below half an ulp of each coordinate: hi + lo is no float64."""
    ulp = np.spacing(np.abs(points))
    return rng.uniform(-0.5, 0.5, size=points.shape) * ulp


def _nudge(ranges: npt.NDArray[np.floating[Any]], ulps: FloatArray) -> npt.NDArray[Any]:
    """Each range moved by ``ulps`` (integers, either sign) steps of its own dtype."""
    out = ranges.copy()
    steps = np.asarray(ulps, dtype=np.int64)
    for k in range(int(np.abs(steps).max(initial=0))):
        up, down = steps > k, steps < -k
        out = np.where(up, np.nextafter(out, np.inf), np.where(down, np.nextafter(out, 0), out))
    return out.astype(ranges.dtype)


def _round_sqrt(d2: int, k: int, bits: int) -> float:
    # mpmath's square root is correctly rounded at the requested precision.
    root = libmp.mpf_sqrt(libmp.from_int(d2), bits, libmp.round_nearest)
    return float(mpmath.mpf(libmp.mpf_shift(root, k)))


_round_sqrt_u = np.frompyfunc(_round_sqrt, 3, 1)


def exact_ranges(
    stations: FloatArray, points_hi: FloatArray, points_lo: FloatArray, dtype: Any
) -> npt.NDArray[np.floating[Any]]:
    """Distances from (hi + lo) points to the stations, correctly rounded to ``dtype``.

    stations: (N, 3, 3) float64 (the unrounded geometry); points: (N, 3).
    """
    dt = float_dtype(dtype, argument="dtype")
    n = stations.shape[0]
    ints, k = scaled_integers(
        np.concatenate([stations.reshape(n, 9), points_hi, points_lo], axis=1)
    )
    p = [ints[:, 9 + j] + ints[:, 12 + j] for j in range(3)]
    out = np.empty((n, 3))
    bits = np.finfo(dt).nmant + 1
    for i in range(3):
        d2 = sum((p[j] - ints[:, 3 * i + j]) ** 2 for j in range(3))
        out[:, i] = _round_sqrt_u(d2, k.astype(object), bits).astype(np.float64)
    with np.errstate(over="ignore"):
        return out.astype(dt)


# ---------------------------------------------------------------- families


@dataclass(frozen=True)
class Sweep:
    """The singularity parameter and its values."""

    parameter: str
    values: tuple[float, ...]


@dataclass(frozen=True)
class Family:
    """A case family as described by its TOML file."""

    name: str
    description: str
    generator: str
    parameters: dict[str, float]
    sweep: Sweep
    instances: int
    seed: int
    source: str = ""
    #: The data dtypes the family is meant for (a float64 range end overflows float32).
    dtypes: tuple[str, ...] = ("float32", "float64")
    #: The regime a user recognises, for the report's recommendation (default: the name).
    regime: str = ""
    #: What the report uses the family for (:data:`ROLES`).
    roles: tuple[str, ...] = ()
    #: For the ``replay`` generator: the cases' exact (stations[9], ranges[3]) values.
    cases: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...] = ()

    def blocks(self, instances: int | None = None) -> list[tuple[int, int, int]]:
        """The family's work units: (sweep index, block number, case count).

        Each block of at most BLOCK cases has its own seed, so the cases do not
        depend on how a sweep is chunked or parallelised.
        """
        n = self.instances if instances is None or self.generator == "replay" else instances
        return [
            (i, b, min(BLOCK, n - b * BLOCK))
            for i in range(len(self.sweep.values))
            for b in range((n + BLOCK - 1) // BLOCK)
        ]

    def generate_block(
        self, dtype: Any, index: int, block: int, count: int, instances: int | None = None
    ) -> CaseBatch:
        """The cases of one block, ranges correctly rounded to ``dtype``."""
        n = self.instances if instances is None else instances
        if self.generator == "replay":
            return self._replay_block(dtype, block, count)
        spec = _GENERATORS[self.generator]
        value = self.sweep.values[index]
        rng = np.random.default_rng([self.seed, index, block])
        made = spec.func(rng, value, count, **self.parameters)
        st, pt = made[0], made[1]
        if len(made) == 3:
            # An exact construction: the point as given, then the ranges nudged.
            ranges = _nudge(exact_ranges(st, pt, np.zeros_like(pt), dtype), made[2])
        else:
            ranges = exact_ranges(st, pt, _sub_ulp(rng, pt), dtype)
        ids = index * n + block * BLOCK + np.arange(count)
        return CaseBatch(
            self.name, self.sweep.parameter, np.full(count, value), st, ranges, pt, ids, self.seed
        )

    def _replay_block(self, dtype: Any, block: int, count: int) -> CaseBatch:
        rows = self.cases[block * BLOCK : block * BLOCK + count]
        st = np.array([r[0] for r in rows], dtype=np.float64).reshape(-1, 3, 3)
        rg = np.array([r[1] for r in rows], dtype=np.float64).reshape(-1, 3)
        dt = float_dtype(dtype, argument="dtype")
        with np.errstate(over="ignore"):
            ranges = rg.astype(dt)
        ids = block * BLOCK + np.arange(len(rows))
        return CaseBatch(
            self.name,
            self.sweep.parameter,
            np.zeros(len(rows)),
            st,
            ranges,
            np.full((len(rows), 3), np.nan),
            ids,
            self.seed,
        )

    def generate(self, dtype: Any, *, instances: int | None = None) -> CaseBatch:
        """All cases of the family with ranges rounded to ``dtype`` (seeded, reproducible)."""
        parts = [
            self.generate_block(dtype, i, b, c, instances) for i, b, c in self.blocks(instances)
        ]
        return CaseBatch(
            self.name,
            self.sweep.parameter,
            np.concatenate([p.values for p in parts]),
            np.concatenate([p.stations for p in parts]),
            np.concatenate([p.ranges for p in parts]),
            np.concatenate([p.points for p in parts]),
            np.concatenate([p.case_ids for p in parts]),
            self.seed,
        )


@dataclass(frozen=True)
class CaseBatch:
    """Generated cases: stations (N, 3, 3) float64 (unrounded), ranges (N, 3) in the
    working dtype, true points (N, 3), sweep values (N,), case ids (N,)."""

    family: str
    parameter: str
    values: FloatArray
    stations: FloatArray
    ranges: npt.NDArray[np.floating[Any]]
    points: FloatArray
    case_ids: npt.NDArray[np.int64]
    seed: int


#: Roles a family file may give its family in the report: "heatmap" (drawn over its
#: acquisition grid), "kahan_claim" (a singularity the claim on Kahan's factorizations is
#: judged on), "where_figure" (a panel of the where-the-bits-go figure).
ROLES = ("heatmap", "kahan_claim", "where_figure")


class FamilyError(ValueError):
    """A family file is malformed (names the file and the problem)."""


def _finite_list(value: Any, where: str, key: str) -> list[float]:
    if not isinstance(value, list):
        raise FamilyError(f"{where}: sweep.{key} must be a list of numbers, got {value!r}")
    if len(value) > MAX_SWEEP_VALUES:
        raise FamilyError(
            f"{where}: sweep.{key} has {len(value)} values; at most {MAX_SWEEP_VALUES}"
        )
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise FamilyError(f"{where}: sweep.{key} must hold finite numbers, got {v!r}")
        out.append(float(v))
    return out


def _sweep(data: dict[str, Any], where: str) -> Sweep:
    if not isinstance(data, dict) or "parameter" not in data:
        raise FamilyError(f"{where}: [sweep] needs a 'parameter' name")
    unknown = set(data) - {"parameter", "values", "logspace", "extra"}
    if unknown:
        raise FamilyError(f"{where}: unknown keys in [sweep]: {sorted(unknown)}")
    values: list[float] = []
    if "values" in data:
        values += _finite_list(data["values"], where, "values")
    if "logspace" in data:
        ls = data["logspace"]
        try:
            start, stop, points = float(ls["start"]), float(ls["stop"]), int(ls["points"])
        except (KeyError, TypeError, ValueError) as exc:
            raise FamilyError(f"{where}: sweep.logspace needs start, stop, points") from exc
        if not (0 < start < math.inf and 0 < stop < math.inf) or points < 1:
            raise FamilyError(f"{where}: sweep.logspace needs positive start, stop and points")
        if points > MAX_SWEEP_VALUES:
            raise FamilyError(
                f"{where}: sweep.logspace points = {points}; at most {MAX_SWEEP_VALUES}"
            )
        values += [float(v) for v in np.logspace(math.log10(start), math.log10(stop), points)]
    values += _finite_list(data.get("extra", []), where, "extra")
    if not values:
        raise FamilyError(f"{where}: the sweep has no values")
    return Sweep(str(data["parameter"]), tuple(values))


def parse_family(data: dict[str, Any], source: str = "<dict>") -> Family:
    """Validate a family description (the parsed TOML) and return the Family."""
    for key in ("name", "description", "generator", "sweep", "instances", "seed"):
        if key not in data:
            raise FamilyError(f"{source}: missing required key '{key}'")
    name = data["name"]
    if not isinstance(name, str) or not _NAME.match(name):
        raise FamilyError(
            f"{source}: name {name!r} must be letters, digits, '_', '.' or '-' (no path), "
            "at most 64 characters"
        )
    gen = data["generator"]
    if gen == "replay":
        return _parse_replay(data, source)
    if gen not in _GENERATORS:
        raise FamilyError(f"{source}: unknown generator {gen!r}; known: {', '.join(_GENERATORS)}")
    spec = _GENERATORS[gen]
    params = dict(spec.defaults)
    for key, value in dict(data.get("parameters", {})).items():
        if key not in spec.defaults:
            raise FamilyError(
                f"{source}: generator {gen!r} has no parameter {key!r}; "
                f"it takes: {', '.join(spec.defaults) or 'none'}"
            )
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise FamilyError(f"{source}: parameter {key!r} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise FamilyError(f"{source}: parameter {key!r} must be finite, got {value!r}")
        params[key] = float(value)
    if "min_angle" in params and not 0 < params["min_angle"] < 60:
        raise FamilyError(
            f"{source}: parameter 'min_angle' must lie strictly between 0 and 60 degrees "
            f"(no triangle has every angle ≥ 60° but the equilateral), got {params['min_angle']:g}"
        )
    instances = data["instances"]
    if isinstance(instances, bool) or not isinstance(instances, int) or instances < 1:
        raise FamilyError(f"{source}: 'instances' must be a positive integer, got {instances!r}")
    if instances > MAX_INSTANCES:
        raise FamilyError(f"{source}: 'instances' = {instances}; at most {MAX_INSTANCES}")
    seed = data["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FamilyError(f"{source}: 'seed' must be a non-negative integer")
    unknown = set(data) - {
        "name",
        "description",
        "generator",
        "parameters",
        "sweep",
        "instances",
        "seed",
        "dtypes",
        "regime",
        "roles",
    }
    if unknown:
        raise FamilyError(f"{source}: unknown keys {sorted(unknown)}")
    fam = Family(
        str(data["name"]),
        str(data["description"]),
        gen,
        params,
        _sweep(data["sweep"], source),
        instances,
        seed,
        source,
        _dtypes(data.get("dtypes", ["float32", "float64"]), source),
        _text(data.get("regime", data["name"]), "regime", source),
        _roles(data.get("roles", []), source),
    )
    # A few cases of every sweep value now: parameters no generator can honour are
    # refused at once, naming the parameter, not after a sweep has started.
    for value in fam.sweep.values[:8]:
        try:
            with np.errstate(all="ignore"):
                spec.func(np.random.default_rng(0), value, 4, **params)
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            raise FamilyError(f"{source}: {exc}") from exc
    return fam


def _text(value: Any, key: str, source: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise FamilyError(f"{source}: '{key}' must be a non-empty string")
    return value


def _roles(value: Any, source: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(v in ROLES for v in value):
        raise FamilyError(f"{source}: 'roles' must be a list of {', '.join(ROLES)}")
    return tuple(value)


def _dtypes(value: Any, source: str) -> tuple[str, ...]:
    known = ("float32", "float64")
    if not isinstance(value, list) or not value or not all(v in known for v in value):
        raise FamilyError(f"{source}: 'dtypes' must be a non-empty list of {', '.join(known)}")
    return tuple(dict.fromkeys(str(v) for v in value))


def _number(value: Any, where: str) -> float:
    if isinstance(value, str):
        try:
            return float.fromhex(value)
        except (ValueError, OverflowError) as exc:
            raise FamilyError(f"{where}: {value!r} is not a finite hex float") from exc
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FamilyError(f"{where}: {value!r} is not a number")
    return float(value)


def _parse_replay(data: dict[str, Any], source: str) -> Family:
    """A ``replay`` family: explicit cases (hex floats replay bit for bit)."""
    unknown = set(data) - {
        "name",
        "description",
        "generator",
        "sweep",
        "instances",
        "seed",
        "cases",
    }
    if unknown:
        raise FamilyError(f"{source}: unknown keys {sorted(unknown)}")
    rows = data.get("cases")
    if not isinstance(rows, list) or not rows:
        raise FamilyError(f"{source}: a replay family needs a non-empty [[cases]] list")
    parsed = []
    for i, row in enumerate(rows):
        where = f"{source}: cases[{i}]"
        st, rg = row.get("stations"), row.get("ranges")
        if not isinstance(st, list) or len(st) != 9 or not isinstance(rg, list) or len(rg) != 3:
            raise FamilyError(f"{where} needs 9 station coordinates and 3 ranges")
        parsed.append((tuple(_number(v, where) for v in st), tuple(_number(v, where) for v in rg)))
    if data["instances"] != len(parsed):
        raise FamilyError(f"{source}: 'instances' must equal the number of cases ({len(parsed)})")
    return Family(
        str(data["name"]),
        str(data["description"]),
        "replay",
        {},
        _sweep(data["sweep"], source),
        len(parsed),
        int(data["seed"]),
        source,
        cases=tuple(parsed),
    )


def load_family(path: str | Path) -> Family:
    """Read and validate one family file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise FamilyError(f"{p}: not valid TOML: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise FamilyError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    except OSError as exc:
        raise FamilyError(f"{p}: cannot read it ({exc.strerror})") from exc
    return parse_family(data, str(p))


def default_cases_dir() -> Path:
    """The repository's ``cases/`` folder."""
    return Path(__file__).resolve().parent.parent / "cases"


def load_families(directory: str | Path | None = None) -> dict[str, Family]:
    """Every ``*.toml`` family in ``directory`` (default: the repository's cases/), by name."""
    d = default_cases_dir() if directory is None else Path(directory)
    if not d.is_dir():
        raise FamilyError(f"{d}: no such folder of family files")
    fams: dict[str, Family] = {}
    for p in sorted(d.glob("*.toml")):
        fam = load_family(p)
        if fam.name in fams:
            raise FamilyError(
                f"{p}: family name {fam.name!r} is also used by {fams[fam.name].source}"
            )
        fams[fam.name] = fam
    return fams


# The edge-of-the-input-space generators register themselves on import.
from roundoff import edge_generators  # noqa: E402, F401
