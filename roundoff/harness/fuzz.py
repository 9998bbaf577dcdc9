"""Worst-case search: inputs that maximise an evaluation's bits lost.

A seeded (1 + λ) evolution strategy, vectorised: the pool starts from the
worst cases of the case families, and each round every pool member spawns
mutants (relative perturbations of all twelve inputs at a random scale from
2⁻⁵² to 2⁻², ulp nudges of a few inputs, moves of the ranges alone); a member
is replaced by its best mutant when that loses more bits. Every candidate is
measured against the exact truth. Pure computation: progress is a callback.
"""

from __future__ import annotations

import re
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.api import trilaterate
from roundoff.cases import Family, load_families
from roundoff.core.dtypes import PRECISIONS
from roundoff.methods import get_method
from roundoff.metrics import condition_number, coordinate_scale, judge, near_boundary
from roundoff.truth import solve

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Found:
    """The worst cases found, worst first: stations (K, 3, 3), ranges (K, 3) (values
    exactly representable in the data dtype, held as float64), bits lost (K,)."""

    method: str
    precision: str
    stations: FloatArray
    ranges: FloatArray
    bits: FloatArray
    evaluations: int
    seconds: float
    seed: int


def measure_bits(
    stations: FloatArray, ranges: FloatArray, method: str, precision: str
) -> FloatArray:
    """Bits lost of a method at a precision on each case, by the harness's rule.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In the precision's data dtype.
    method, precision : str

    Returns
    -------
    ndarray, shape (N,)
        :func:`roundoff.metrics.judge`'s bits lost (capped at the data precision,
        a total loss where no answer is given although the exact problem has
        one); -inf where the exact problem has no real solution (judged by status,
        not searched for).
    """
    bits = judged(stations, ranges, method, precision)["bits_lost"]
    return np.where(np.isfinite(bits), bits, -np.inf)


def judged(
    stations: FloatArray, ranges: FloatArray, method: str, precision: str
) -> dict[str, npt.NDArray[Any]]:
    """What the harness records of each case: bits lost, ρ, κ and whether it is in the
    band (where a NO_REAL_SOLUTION is allowed): the numbers ``roundoff fuzz`` prints and
    the report's fuzzing table shows.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
    method, precision : str

    Returns
    -------
    dict of str to ndarray, shape (N,)
        ``bits_lost``, ``rho`` (NaN where judged by status), ``kappa``, ``in_band``.
    """
    dtype, compute = PRECISIONS[precision]
    st = stations.astype(dtype)
    rg = ranges.astype(dtype)
    ref = solve(st, rg, dtype=dtype)
    sol = trilaterate(st, rg, method=method, dtype=dtype, compute_dtype=compute)
    kappa = condition_number(st, rg, ref)
    band = near_boundary(ref, kappa, rg, coordinate_scale(st, ref))
    j = judge(sol, ref, st, kappa, band)
    return {"bits_lost": j.bits_lost, "rho": j.rho, "kappa": kappa, "in_band": band.astype(bool)}


def _mutate(
    rng: np.random.Generator, st: FloatArray, rg: FloatArray, children: int, dtype: str
) -> tuple[FloatArray, FloatArray]:
    n = st.shape[0]
    x = np.concatenate([st.reshape(n, 9), rg], axis=1)
    x = np.repeat(x, children, axis=0)
    m = x.shape[0]
    kind = rng.integers(0, 3, m)
    # (0) every input perturbed relatively at one random scale
    scale = 2.0 ** rng.uniform(-52, -2, m)
    rel = x * (1 + scale[:, None] * rng.normal(size=x.shape))
    # (1) a few inputs nudged by a few ulps of the data dtype
    dt = np.dtype(dtype)
    xd = x.astype(dt)
    ulp = np.spacing(np.abs(xd)).astype(np.float64)
    mask = rng.uniform(size=x.shape) < 0.25
    nudge = x + mask * rng.integers(-16, 17, x.shape) * ulp
    # (2) the ranges alone, relatively
    rng_only = x.copy()
    rng_only[:, 9:] *= 1 + scale[:, None] * rng.normal(size=(m, 3))
    y = np.where((kind == 0)[:, None], rel, np.where((kind == 1)[:, None], nudge, rng_only))
    with np.errstate(over="ignore", invalid="ignore"):
        y = y.astype(dt).astype(np.float64)
    y[:, 9:] = np.abs(y[:, 9:])
    return y[:, :9].reshape(m, 3, 3), y[:, 9:]


Progress = Callable[[float, int, float], None]


def search(
    method: str,
    precision: str,
    *,
    seconds: float = 60.0,
    families: list[Family] | None = None,
    seed: int = 0,
    pool: int = 16,
    children: int = 64,
    keep: int = 10,
    start_instances: int = 20,
    progress: Progress | None = None,
    until_bits: float | None = None,
) -> Found:
    """Search for the inputs on which a method loses most bits.

    Parameters
    ----------
    method, precision : str
        What is searched.
    seconds : float
        The time budget.
    families : list of Family, optional
        Where the search starts (default every shipped family).
    seed : int
    pool, children : int
        Pool members, and mutants of each per round.
    keep : int
        Worst cases returned.
    start_instances : int
        Cases per sweep value drawn from each family to seed the pool.
    progress : callable, optional
        ``progress(elapsed_s, evaluations, best_bits)``, once per round.
    until_bits : float, optional
        Stop before the budget is spent once a case loses at least this many bits
        (checked after the starting pool and after every round).

    Returns
    -------
    Found
        The worst cases, worst first, with their bits lost.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r}; known: {', '.join(PRECISIONS)}")
    dtype = PRECISIONS[precision][0]
    fams = families if families is not None else list(load_families().values())
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    st_parts, rg_parts = [], []
    for fam in fams:
        b = fam.generate(dtype, instances=start_instances)
        st_parts.append(b.stations.astype(dtype).astype(np.float64))
        rg_parts.append(b.ranges.astype(np.float64))
    st0 = np.concatenate(st_parts)
    rg0 = np.concatenate(rg_parts)
    bits0 = measure_bits(st0, rg0, method, precision)
    evaluations = bits0.size
    order = np.argsort(-bits0, kind="stable")[:pool]
    cur_st, cur_rg, cur_bits = st0[order], rg0[order], bits0[order]
    # Everything seen, for the final top-k (duplicates removed at the end).
    seen_st, seen_rg, seen_bits = [st0], [rg0], [bits0]

    def reached() -> bool:
        return until_bits is not None and float(cur_bits.max(initial=-np.inf)) >= until_bits

    while time.perf_counter() - t0 < seconds and not reached():
        kid_st, kid_rg = _mutate(rng, cur_st, cur_rg, children, dtype)
        kid_bits = measure_bits(kid_st, kid_rg, method, precision)
        evaluations += kid_bits.size
        per = kid_bits.reshape(len(cur_bits), children)
        best = per.argmax(axis=1)
        idx = np.arange(len(cur_bits)) * children + best
        better = kid_bits[idx] > cur_bits
        cur_st = np.where(better[:, None, None], kid_st[idx], cur_st)
        cur_rg = np.where(better[:, None], kid_rg[idx], cur_rg)
        cur_bits = np.where(better, kid_bits[idx], cur_bits)
        seen_st.append(kid_st[idx])
        seen_rg.append(kid_rg[idx])
        seen_bits.append(kid_bits[idx])
        if progress:
            progress(time.perf_counter() - t0, evaluations, float(cur_bits.max()))
    all_st = np.concatenate(seen_st)
    all_rg = np.concatenate(seen_rg)
    all_bits = np.concatenate(seen_bits)
    key = np.concatenate([all_st.reshape(-1, 9), all_rg], axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    first = first[np.argsort(-all_bits[first], kind="stable")][:keep]
    return Found(
        method,
        precision,
        all_st[first],
        all_rg[first],
        all_bits[first],
        evaluations,
        time.perf_counter() - t0,
        seed,
    )


def to_toml(found: Found, name: str, description: str) -> str:
    """A replayable family file of a search's findings (exact values as hex floats).

    Parameters
    ----------
    found : Found
    name : str
        The family name (see :func:`found_names`).
    description : str

    Returns
    -------
    str
        TOML text that :func:`roundoff.cases.load_family` replays bit for bit.
    """
    lines = [
        f'name = "{name}"',
        f'description = "{description}"',
        'generator = "replay"',
        f"instances = {found.bits.size}",
        f"seed = {found.seed}",
        "",
        "[sweep]",
        'parameter = "rank"',
        "values = [0.0]",
    ]
    for st, rg, b in zip(found.stations, found.ranges, found.bits, strict=True):
        hexes = ", ".join(f'"{float(v).hex()}"' for v in st.ravel())
        rhex = ", ".join(f'"{float(v).hex()}"' for v in rg)
        lines += [
            "",
            "[[cases]]",
            f"# {found.method} at {found.precision} loses {b:.3f} bits",
            f"stations = [{hexes}]",
            f"ranges = [{rhex}]",
            f"bits_lost = {float(b)!r}",
        ]
    return "\n".join(lines) + "\n"


def describe_case(stations: Any, ranges: Any) -> str:
    """One case as exact hex floats, for printing.

    Parameters
    ----------
    stations : array-like, shape (3, 3)
    ranges : array-like, shape (3,)

    Returns
    -------
    str
    """
    st = ", ".join(float(v).hex() for v in np.asarray(stations).ravel())
    rg = ", ".join(float(v).hex() for v in np.asarray(ranges).ravel())
    return f"stations [{st}]  ranges [{rg}]"


def found_names(method: str, precision: str) -> tuple[str, str]:
    """The family name and file name of a search's findings.

    Parameters
    ----------
    method, precision : str
        What was searched (a user's ``module:function`` included).

    Returns
    -------
    tuple of str
        (family name, file name): safe identifiers, as family names must be.
    """
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", f"{method}-{precision}")
    return f"found-{safe}", f"{safe}.toml"


def read_found(folder: str | Path) -> list[dict[str, object]]:
    """The findings of earlier searches: the inverse of :func:`to_toml`.

    Parameters
    ----------
    folder : str or Path
        A folder of files written by ``roundoff fuzz`` (missing: no findings).

    Returns
    -------
    list of dict
        Per file with cases: ``method``, ``precision``, ``bits_lost`` (of its worst
        case when searched), that case's ``stations`` and ``ranges`` (hex floats
        joined by ", ") and the ``file``.
    """
    out: list[dict[str, object]] = []
    for path in sorted(Path(folder).glob("*.toml")):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        method, _, precision = path.stem.rpartition("-")
        rows = data.get("cases") or []
        if not rows:
            continue
        first = rows[0]
        out.append(
            {
                "method": method,
                "precision": precision,
                "bits_lost": first.get("bits_lost"),
                "stations": ", ".join(first["stations"]),
                "ranges": ", ".join(first["ranges"]),
                "file": str(path),
            }
        )
    return out


def replay_found(found: list[dict[str, object]]) -> list[dict[str, object]]:
    """Each finding with its worst case's bits lost under the current code.

    Parameters
    ----------
    found : list of dict
        As :func:`read_found` returns them.

    Returns
    -------
    list of dict
        The same entries with ``replayed`` (bits lost now) added; findings of methods
        that are no longer registered are left out.
    """
    from roundoff.cases import load_family
    from roundoff.harness.run import run

    out = []
    for f in found:
        fam = load_family(str(f["file"]))
        method, precision = str(f["method"]), str(f["precision"])
        try:
            get_method(method)
        except (ValueError, TypeError):
            continue
        t = run([fam], [method], [precision], workers=1)
        bits = t.column("bits_lost").to_numpy()
        if not np.isfinite(bits).any():
            out.append({**f, "replayed": 0.0})
            continue
        # The worst case now, with its ρ, κ and band (the numbers `roundoff fuzz` prints).
        k = int(np.nanargmax(bits))
        now = {c: t.column(c)[k].as_py() for c in ("rho", "kappa", "in_band")}
        out.append({**f, "replayed": float(bits[k]), **now})
    return out
