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
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt
from mpmath import libmp

from roundoff.dtypes import float_dtype
from roundoff.dyadic import scaled_integers

FloatArray = npt.NDArray[np.float64]
Generator = Callable[..., tuple[FloatArray, FloatArray]]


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


def well_shaped_triangles(rng: np.random.Generator, count: int, min_angle_deg: float) -> FloatArray:
    """(count, 3, 3) triangles in the z = 0 plane, longest edge ~1, centred at 0."""
    out = np.empty((0, 3, 3))
    while out.shape[0] < count:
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


def _signs(rng: np.random.Generator, count: int) -> FloatArray:
    return np.where(rng.uniform(size=count) < 0.5, -1.0, 1.0)


# ---------------------------------------------------------------- generators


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
    tri = well_shaped_triangles(rng, count, min_angle)
    h = rng.uniform(0.3, 1.0, size=count) * _signs(rng, count)
    pts = points_over(rng, tri, h, 0.5)
    st, pt = place(rng, tri, pts, offset)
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


# ---------------------------------------------------------------- exact ranges


def _sub_ulp(rng: np.random.Generator, points: FloatArray) -> FloatArray:
    """A random offset below half an ulp of each coordinate: hi + lo is no float64."""
    ulp = np.spacing(np.abs(points))
    return rng.uniform(-0.5, 0.5, size=points.shape) * ulp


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

    def generate(self, dtype: Any, *, instances: int | None = None) -> CaseBatch:
        """All cases of the family with ranges rounded to ``dtype`` (seeded, reproducible)."""
        spec = _GENERATORS[self.generator]
        count = self.instances if instances is None else instances
        st_parts, pt_parts, lo_parts, vals = [], [], [], []
        for index, value in enumerate(self.sweep.values):
            rng = np.random.default_rng([self.seed, index])
            st, pt = spec.func(rng, value, count, **self.parameters)
            st_parts.append(st)
            pt_parts.append(pt)
            lo_parts.append(_sub_ulp(rng, pt))
            vals.append(np.full(count, value))
        stations = np.concatenate(st_parts)
        points = np.concatenate(pt_parts)
        lo = np.concatenate(lo_parts)
        ranges = exact_ranges(stations, points, lo, dtype)
        return CaseBatch(
            self.name,
            self.sweep.parameter,
            np.concatenate(vals),
            stations,
            ranges,
            points,
            np.arange(stations.shape[0]),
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
    extra: dict[str, Any] = field(default_factory=dict)


class FamilyError(ValueError):
    """A family file is malformed (names the file and the problem)."""


def _sweep(data: dict[str, Any], where: str) -> Sweep:
    if not isinstance(data, dict) or "parameter" not in data:
        raise FamilyError(f"{where}: [sweep] needs a 'parameter' name")
    values: list[float] = []
    if "values" in data:
        values += [float(v) for v in data["values"]]
    if "logspace" in data:
        ls = data["logspace"]
        try:
            start, stop, points = float(ls["start"]), float(ls["stop"]), int(ls["points"])
        except (KeyError, TypeError, ValueError) as exc:
            raise FamilyError(f"{where}: sweep.logspace needs start, stop, points") from exc
        if start <= 0 or stop <= 0 or points < 1:
            raise FamilyError(f"{where}: sweep.logspace needs positive start, stop and points")
        values += [float(v) for v in np.logspace(math.log10(start), math.log10(stop), points)]
    values += [float(v) for v in data.get("extra", [])]
    if not values:
        raise FamilyError(f"{where}: the sweep has no values")
    return Sweep(str(data["parameter"]), tuple(values))


def parse_family(data: dict[str, Any], source: str = "<dict>") -> Family:
    """Validate a family description (the parsed TOML) and return the Family."""
    for key in ("name", "description", "generator", "sweep", "instances", "seed"):
        if key not in data:
            raise FamilyError(f"{source}: missing required key '{key}'")
    gen = data["generator"]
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
        params[key] = float(value)
    instances = data["instances"]
    if isinstance(instances, bool) or not isinstance(instances, int) or instances < 1:
        raise FamilyError(f"{source}: 'instances' must be a positive integer")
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
    }
    if unknown:
        raise FamilyError(f"{source}: unknown keys {sorted(unknown)}")
    return Family(
        str(data["name"]),
        str(data["description"]),
        gen,
        params,
        _sweep(data["sweep"], source),
        instances,
        seed,
        source,
    )


def load_family(path: str | Path) -> Family:
    """Read and validate one family file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise FamilyError(f"{p}: not valid TOML: {exc}") from exc
    return parse_family(data, str(p))


def default_cases_dir() -> Path:
    """The repository's ``cases/`` folder."""
    return Path(__file__).resolve().parent.parent / "cases"


def load_families(directory: str | Path | None = None) -> dict[str, Family]:
    """Every ``*.toml`` family in ``directory`` (default: the repository's cases/), by name."""
    d = default_cases_dir() if directory is None else Path(directory)
    fams: dict[str, Family] = {}
    for p in sorted(d.glob("*.toml")):
        fam = load_family(p)
        if fam.name in fams:
            raise FamilyError(
                f"{p}: family name {fam.name!r} is also used by {fams[fam.name].source}"
            )
        fams[fam.name] = fam
    return fams
