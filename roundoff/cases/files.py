"""The family file format: TOML read, validated and turned into a :class:`Family`.

Every mistake in a file is a :class:`FamilyError` naming the file and the
key. The families that ship with roundoff are the files of the top-level ``cases/``
folder; the build copies them into the package (``roundoff/families``), so that an
installed package works outside a source checkout.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

import numpy as np

from roundoff.cases.model import (
    MAX_INSTANCES,
    MAX_SWEEP_VALUES,
    NAME_PATTERN,
    ROLES,
    Family,
    Sweep,
)
from roundoff.cases.registry import known_generators
from roundoff.core.portable import log_spaced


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
        values += log_spaced(start, stop, points)
    values += _finite_list(data.get("extra", []), where, "extra")
    if not values:
        raise FamilyError(f"{where}: the sweep has no values")
    return Sweep(str(data["parameter"]), tuple(values))


#: The keys a family file may have.
_KEYS = {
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


def _parameters(given: Any, defaults: dict[str, float], gen: str, source: str) -> dict[str, float]:
    """The generator's parameters: its defaults, overridden by finite numbers it takes."""
    params = dict(defaults)
    for key, value in dict(given).items():
        if key not in defaults:
            raise FamilyError(
                f"{source}: generator {gen!r} has no parameter {key!r}; "
                f"it takes: {', '.join(defaults) or 'none'}"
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
    return params


def _counts(data: dict[str, Any], source: str) -> tuple[int, int]:
    """``instances`` (1..MAX_INSTANCES) and ``seed`` (≥ 0), both integers."""
    instances = data["instances"]
    if isinstance(instances, bool) or not isinstance(instances, int) or instances < 1:
        raise FamilyError(f"{source}: 'instances' must be a positive integer, got {instances!r}")
    if instances > MAX_INSTANCES:
        raise FamilyError(f"{source}: 'instances' = {instances}; at most {MAX_INSTANCES}")
    seed = data["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FamilyError(f"{source}: 'seed' must be a non-negative integer")
    return instances, seed


def parse_family(data: dict[str, Any], source: str = "<dict>") -> Family:
    """Validate a family description (the parsed TOML) and return the Family.

    Parameters
    ----------
    data : dict
        The parsed file.
    source : str
        Where it came from, for the messages.

    Returns
    -------
    Family
        :class:`FamilyError` names the source and the key at fault; a few cases of
        every sweep value are generated at once, so parameters no generator can
        honour are refused here, not in a sweep.
    """
    for key in ("name", "description", "generator", "sweep", "instances", "seed"):
        if key not in data:
            raise FamilyError(f"{source}: missing required key '{key}'")
    name = data["name"]
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise FamilyError(
            f"{source}: name {name!r} must be letters, digits, '_', '.' or '-' (no path), "
            "at most 64 characters"
        )
    gen = data["generator"]
    if gen == "replay":
        return _parse_replay(data, source)
    generators = known_generators()
    if gen not in generators:
        raise FamilyError(f"{source}: unknown generator {gen!r}; known: {', '.join(generators)}")
    spec = generators[gen]
    params = _parameters(data.get("parameters", {}), spec.defaults, gen, source)
    instances, seed = _counts(data, source)
    unknown = set(data) - _KEYS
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
        if not isinstance(row, dict):
            raise FamilyError(f"{where} must be a table with 'stations' and 'ranges', got {row!r}")
        st, rg = row.get("stations"), row.get("ranges")
        if not isinstance(st, list) or len(st) != 9 or not isinstance(rg, list) or len(rg) != 3:
            raise FamilyError(f"{where} needs 9 station coordinates and 3 ranges")
        parsed.append((tuple(_number(v, where) for v in st), tuple(_number(v, where) for v in rg)))
    if data["instances"] != len(parsed):
        raise FamilyError(f"{source}: 'instances' must equal the number of cases ({len(parsed)})")
    _counts(data, source)  # instances and seed: integers in range, said with the file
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


def load_family(path: str | Path | Traversable) -> Family:
    """Read and validate one family file.

    Parameters
    ----------
    path : str, Path or Traversable
        A TOML family file (a packaged resource works too).

    Returns
    -------
    Family
        The validated family; :class:`FamilyError` names the file and the problem.
    """
    p: Path | Traversable = Path(path) if isinstance(path, str) else path
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise FamilyError(f"{p}: not valid TOML: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise FamilyError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    except OSError as exc:
        raise FamilyError(f"{p}: cannot read it ({exc.strerror})") from exc
    return parse_family(data, str(p))


def default_cases_dir() -> Traversable:
    """The families that ship with roundoff: the checkout's top-level ``cases/`` folder.

    An installed copy carries the same files as package data (``roundoff/families``,
    mapped from ``cases/`` by the build); a checkout (also an editable install) reads
    ``cases/`` itself, so an edit there is what ``roundoff cases`` lists.

    Returns
    -------
    Traversable
        The installed copy's ``roundoff/families``, else the checkout's ``cases/``.
    """
    installed = resources.files("roundoff").joinpath("families")
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "cases"


def load_families(directory: str | Path | Traversable | None = None) -> dict[str, Family]:
    """Every ``*.toml`` family of a folder, by name.

    Parameters
    ----------
    directory : str, Path or Traversable, optional
        A folder of family files (default: the shipped ones, :func:`default_cases_dir`).

    Returns
    -------
    dict of str to Family
        The families in file-name order; two files with one family name are a
        :class:`FamilyError`, as is a folder that does not exist.
    """
    d: Path | Traversable = (
        default_cases_dir()
        if directory is None
        else Path(directory)
        if isinstance(directory, str)
        else directory
    )
    if not d.is_dir():
        raise FamilyError(f"{d}: no such folder of family files")
    fams: dict[str, Family] = {}
    for p in sorted((f for f in d.iterdir() if f.name.endswith(".toml")), key=lambda f: f.name):
        fam = load_family(p)
        if fam.name in fams:
            raise FamilyError(
                f"{p}: family name {fam.name!r} is also used by {fams[fam.name].source}"
            )
        fams[fam.name] = fam
    return fams
