"""Case families for more than three stations: geometries, noise, and their files.

A multi-station family (``cases/multi/*.toml``) names a geometry
generator, the station counts n it is run with, a sweep (the distance to its
singularity, or the noise level) and the range noise σ_r as a fraction of the
array's size. Each case draws stations and a true point; its ranges are the
distances plus N(0, σ_r²) noise, clipped at 0 and rounded to the data dtype. The
true point is kept for the statistical measurement (RMSE against the
Cramér–Rao bound); the exact reference is the minimizer of each solver's
objective for the noisy, rounded ranges (:mod:`roundoff.truth.multistation`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib.resources.abc import Traversable
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.cases.files import FamilyError, default_cases_dir
from roundoff.cases.generators.multi import GEOMETRIES, FloatArray
from roundoff.cases.model import NAME_PATTERN
from roundoff.core import portable
from roundoff.core.dtypes import float_dtype

#: Most cases one family may ask for per (n, sweep value).
MAX_INSTANCES = 100_000
#: Sweep values a family may have at most (each is a block per n and dtype).
MAX_SWEEP_VALUES = 64
#: The largest relative range noise σ_r / size a family may ask for.
MAX_NOISE = 1.0


@dataclass(frozen=True)
class MultiCaseBatch:
    """Cases of one (family, n, sweep value): inputs, the true point, the noise.

    stations (N, n, 3) float64 (rounded to the data dtype), ranges (N, n) in the data
    dtype, point (N, 3) the true point, sigma (N,) the range noise's σ in length
    units, ids (N,) case numbers unique within the family, and anchor_noise (n,) each
    station's σ as a multiple of sigma (all 1 unless the family's anchors differ).
    """

    family: str
    parameter: str
    value: float
    n: int
    stations: FloatArray
    ranges: npt.NDArray[np.floating[Any]]
    point: FloatArray
    sigma: FloatArray
    ids: npt.NDArray[np.int64]
    anchor_noise: FloatArray | None = None

    @property
    def station_sigma(self) -> FloatArray:
        """Each station's σ (N, n): sigma times its anchor factor (sigma itself where
        the anchors are alike, broadcast)."""
        if self.anchor_noise is None:
            return np.broadcast_to(self.sigma[:, None], self.ranges.shape)
        return self.sigma[:, None] * self.anchor_noise


@dataclass(frozen=True)
class MultiFamily:
    """A multi-station family as its file describes it."""

    name: str
    description: str
    generator: str
    parameters: dict[str, float]
    stations: tuple[int, ...]
    parameter: str
    values: tuple[float, ...]
    noise: float
    instances: int
    seed: int
    regime: str = ""
    #: Each station's σ as a multiple of the family's (cycled over the stations: station
    #: i takes the (i mod k)-th); empty: all alike.
    anchor_noise: tuple[float, ...] = ()

    def factors(self, n: int) -> FloatArray | None:
        """The n stations' noise factors (None where the anchors are alike).

        Parameters
        ----------
        n : int

        Returns
        -------
        ndarray, shape (n,), or None
        """
        if not self.anchor_noise:
            return None
        k = len(self.anchor_noise)
        return np.array([self.anchor_noise[i % k] for i in range(n)])

    def generate(self, dtype: Any, n: int, index: int, count: int | None = None) -> MultiCaseBatch:
        """The cases for n stations at the index-th sweep value.

        Parameters
        ----------
        dtype : float32 or float64
            The data dtype the stations and ranges are rounded to.
        n : int
            Number of stations (one of :attr:`stations`).
        index : int
            Index into :attr:`values`.
        count : int, optional
            Cases (default :attr:`instances`); the first ``count`` of a larger run
            are the same cases.

        Returns
        -------
        MultiCaseBatch
        """
        dt = float_dtype(dtype, argument="dtype")
        count = self.instances if count is None else count
        value = self.values[index]
        rng = np.random.default_rng([self.seed, n, index])
        st, pt, size = GEOMETRIES[self.generator](rng, value, count, n, **self.parameters)
        sigma_rel = value if self.parameter == "noise" else self.noise
        sigma = sigma_rel * size
        factors = self.factors(n)
        each = sigma[:, None] if factors is None else sigma[:, None] * factors
        with np.errstate(over="ignore"):
            st_r = st.astype(dt).astype(np.float64)
            dist = portable.norm(st_r - pt[:, None, :], axis=2)
            noisy = np.maximum(dist + each * portable.normal(rng, dist.shape), 0.0)
        ids = index * 1_000_000 + n * 100_000 + np.arange(count)
        return MultiCaseBatch(
            self.name, self.parameter, value, n, st_r, noisy.astype(dt), pt, sigma, ids, factors
        )


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise FamilyError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def parse_multi_family(data: dict[str, Any], source: str = "<dict>") -> MultiFamily:
    """A multi-station family from a parsed TOML table.

    Parameters
    ----------
    data : dict
        Keys name, description, generator, stations (list of n ≥ 3), [anchor_noise]
        (each station's σ as a multiple, cycled), noise (σ_r /
        array size), instances, seed, [parameters], [sweep] (parameter, values).
    source : str
        Where it came from (for error messages).

    Returns
    -------
    MultiFamily
        FamilyError naming the file and key for any mistake.
    """
    known = {
        "name",
        "description",
        "generator",
        "stations",
        "noise",
        "instances",
        "seed",
        "parameters",
        "sweep",
        "regime",
        "anchor_noise",
    }
    unknown = set(data) - known
    if unknown:
        raise FamilyError(f"{source}: unknown keys {sorted(unknown)}")
    name = data.get("name")
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise FamilyError(f"{source}: name must be a file-name-safe identifier, got {name!r}")
    gen = data.get("generator")
    if gen not in GEOMETRIES:
        raise FamilyError(f"{source}: generator {gen!r} unknown; known: {sorted(GEOMETRIES)}")
    ns = data.get("stations")
    if (
        not isinstance(ns, list)
        or not ns
        or not all(isinstance(k, int) and not isinstance(k, bool) and 3 <= k <= 64 for k in ns)
    ):
        raise FamilyError(f"{source}: stations must be a list of counts 3..64, got {ns!r}")
    inst = data.get("instances")
    if not isinstance(inst, int) or isinstance(inst, bool) or not 1 <= inst <= MAX_INSTANCES:
        raise FamilyError(f"{source}: instances must be an int in 1..{MAX_INSTANCES}")
    seed = data.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise FamilyError(f"{source}: seed must be a non-negative int, got {seed!r}")
    sweep, values = _sweep_of(data, source)
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise FamilyError(f"{source}: [parameters] must be a table")
    _check_parameters(gen, params, source)
    noise = _number(data.get("noise", 0.0), f"{source}: noise")
    if not 0.0 <= noise <= MAX_NOISE:
        raise FamilyError(f"{source}: noise must be in [0, {MAX_NOISE}], got {noise!r}")
    fam = MultiFamily(
        name,
        str(data.get("description", "")),
        gen,
        {k: _number(v, f"{source}: parameters.{k}") for k, v in params.items()},
        tuple(ns),
        sweep["parameter"],
        tuple(_number(v, f"{source}: sweep.values") for v in values),
        noise,
        inst,
        seed,
        str(data.get("regime", name)),
        _anchor_noise(data.get("anchor_noise", []), source),
    )
    _draw_every_value(fam, source)
    return fam


#: The largest ratio of two anchors' noise a family may ask for (their weights then
#: differ by its square).
MAX_ANCHOR_RATIO = 1000.0


def _anchor_noise(values: Any, source: str) -> tuple[float, ...]:
    """``anchor_noise``: a list of positive factors, at most MAX_ANCHOR_RATIO apart."""
    if not isinstance(values, list):
        raise FamilyError(f"{source}: anchor_noise must be a list of positive numbers")
    out = tuple(_number(v, f"{source}: anchor_noise") for v in values)
    if any(v <= 0 for v in out):
        raise FamilyError(f"{source}: anchor_noise must be positive, got {list(out)}")
    if out and max(out) > MAX_ANCHOR_RATIO * min(out):
        raise FamilyError(
            f"{source}: anchor_noise spans more than {MAX_ANCHOR_RATIO:g}x: {list(out)}"
        )
    return out


def _sweep_of(data: dict[str, Any], source: str) -> tuple[dict[str, Any], list[Any]]:
    """The [sweep] table and its values (1..MAX_SWEEP_VALUES of them)."""
    sweep = data.get("sweep", {"parameter": "none", "values": [0.0]})
    if not isinstance(sweep, dict) or not isinstance(sweep.get("parameter"), str):
        raise FamilyError(f"{source}: [sweep] needs a parameter name")
    values = sweep.get("values")
    if not isinstance(values, list) or not values:
        raise FamilyError(f"{source}: sweep.values must be a non-empty list")
    if len(values) > MAX_SWEEP_VALUES:
        raise FamilyError(
            f"{source}: sweep.values has {len(values)} values; at most {MAX_SWEEP_VALUES}"
        )
    return sweep, values


def _check_parameters(gen: str, params: dict[str, Any], source: str) -> None:
    """Every [parameters] key is one the geometry takes."""
    takes = _geometry_parameters(gen)
    for key in params:
        if key not in takes:
            raise FamilyError(
                f"{source}: parameters.{key}: generator {gen!r} has no such parameter; "
                f"it takes: {', '.join(takes) or 'none'}"
            )


def _draw_every_value(fam: MultiFamily, source: str) -> None:
    """Every sweep value drawn once, now: a value the generator cannot take is said here,
    with the file and the key, not as a raw error in the middle of a sweep."""
    for i, v in enumerate(fam.values):
        try:
            with np.errstate(all="ignore"):
                batch = fam.generate("float64", min(fam.stations), i, 1)
            bad = not (np.isfinite(batch.stations).all() and np.isfinite(batch.ranges).all())
        except Exception as exc:
            raise FamilyError(f"{source}: sweep.values[{i}] = {v!r}: {exc}") from exc
        if bad:
            raise FamilyError(f"{source}: sweep.values[{i}] = {v!r} gives non-finite cases")


def _geometry_parameters(gen: str) -> list[str]:
    """The keyword parameters a geometry takes (what [parameters] may set)."""
    import inspect

    sig = inspect.signature(GEOMETRIES[gen])
    return [p.name for p in sig.parameters.values() if p.kind is p.KEYWORD_ONLY]


def multi_families_dir() -> Traversable:
    """Where the shipped multi-station family files are: ``cases/multi``.

    Returns
    -------
    Traversable
    """
    return default_cases_dir().joinpath("multi")


def load_multi_families(directory: Traversable | None = None) -> dict[str, MultiFamily]:
    """Every ``*.toml`` multi-station family of a directory, by name.

    Parameters
    ----------
    directory : Traversable, optional
        Default :func:`multi_families_dir`.

    Returns
    -------
    dict of str to MultiFamily
        Sorted by file name.
    """
    folder = multi_families_dir() if directory is None else directory
    out: dict[str, MultiFamily] = {}
    sources: dict[str, str] = {}
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            try:
                data = tomllib.loads(entry.read_text())
            except tomllib.TOMLDecodeError as exc:
                raise FamilyError(f"{entry.name}: not valid TOML ({exc})") from exc
            fam = parse_multi_family(data, entry.name)
            if fam.name in out:
                raise FamilyError(
                    f"{entry.name}: name {fam.name!r} is already the name of "
                    f"{sources[fam.name]}; family names must be unique"
                )
            out[fam.name] = fam
            sources[fam.name] = entry.name
    return out
