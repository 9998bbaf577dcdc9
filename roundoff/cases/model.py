"""The family model: a family (what its file says) and the batches of cases it makes.

A family is a named, seeded generator of (stations, ranges) batches (docs/cases.md): name,
description, generator, parameters, sweep, instances per sweep point, seed. Each case's true point
is chosen first, as a double-double (not a float of any working dtype), its ranges are the exact
distances correctly rounded to the working dtype (:mod:`roundoff.truth.ranges`), and the reference
answer is the exact solution of the rounded inputs (:mod:`roundoff.truth`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.cases.geometry import sub_ulp
from roundoff.cases.registry import get_generator
from roundoff.core.dtypes import float_dtype
from roundoff.truth.ranges import exact_ranges, nudge

FloatArray = npt.NDArray[np.float64]

#: Cases per independently seeded block (the unit of work of a sweep).
BLOCK = 500
#: Limits a family file may not exceed (a typo must not allocate until killed).
MAX_INSTANCES = 1_000_000
MAX_SWEEP_VALUES = 1_000
#: A family name is a file-name-safe identifier (it names result blocks on disk).
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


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
        """The family's work units.

        Each block of at most BLOCK cases has its own seed, so the cases do not depend
        on how a sweep is chunked or parallelised.

        Parameters
        ----------
        instances : int, optional
            Cases per sweep value (default the file's; a replay family keeps its own).

        Returns
        -------
        list of (int, int, int)
            (sweep index, block number, case count).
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
        """The cases of one block, ranges correctly rounded to ``dtype``.

        Parameters
        ----------
        dtype : float32 or float64
        index : int
            The sweep value's index.
        block : int
            The block number.
        count : int
            Cases in it.
        instances : int, optional
            Cases per sweep value (for the case ids).

        Returns
        -------
        CaseBatch
        """
        n = self.instances if instances is None else instances
        if self.generator == "replay":
            return self._replay_block(dtype, block, count)
        spec = get_generator(self.generator)
        value = self.sweep.values[index]
        rng = np.random.default_rng([self.seed, index, block])
        made = spec.func(rng, value, count, **self.parameters)
        st, pt = made[0], made[1]
        if len(made) == 3:
            # An exact construction: the point as given, then the ranges nudged.
            ranges = nudge(exact_ranges(st, pt, np.zeros_like(pt), dtype), made[2])
        else:
            ranges = exact_ranges(st, pt, sub_ulp(rng, pt), dtype)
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
        """All cases of the family (seeded, reproducible).

        Parameters
        ----------
        dtype : float32 or float64
            The ranges' data dtype.
        instances : int, optional
            Cases per sweep value (default the file's).

        Returns
        -------
        CaseBatch
        """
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


def user_batch(stations: Any, points: Any, dtype: Any, seed: int = 0) -> CaseBatch:
    """Cases of one station triple and the points a user cares about.

    Parameters
    ----------
    stations : array-like, shape (3, 3)
        The user's stations p1, p2, p3 (float64).
    points : array-like, shape (N, 3)
        True points; their ranges are the exact distances rounded to ``dtype``.
    dtype : float32 or float64
        The data dtype of the ranges.
    seed : int
        Recorded in the batch (the seed the points were drawn with).

    Returns
    -------
    CaseBatch
        Family "your geometry", no sweep parameter, case ids 0..N-1.
    """
    st = np.asarray(stations, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64)
    if st.shape != (3, 3):
        raise ValueError(f"stations must have shape (3, 3), got {st.shape}")
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    n = pts.shape[0]
    many = np.broadcast_to(st, (n, 3, 3)).copy()
    ranges = exact_ranges(many, pts, np.zeros_like(pts), dtype)
    return CaseBatch(
        USER_FAMILY, "none", np.zeros(n), many, ranges, pts, np.arange(n, dtype=np.int64), seed
    )


#: The family name of :func:`user_batch`'s cases.
USER_FAMILY = "your geometry"
