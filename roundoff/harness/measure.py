"""Measuring: one block of a family, or any batch, against the exact truth.

Every method × precision on the same cases, each row's values read off the one
schema (:mod:`roundoff.harness.schema`); and the timing of each method.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.api import trilaterate
from roundoff.cases import CaseBatch, Family
from roundoff.core.dtypes import PRECISIONS, float_dtype
from roundoff.core.solution import Solution
from roundoff.harness.schema import Measured, row_values
from roundoff.localize.culprits import LOSS_BITS
from roundoff.localize.trace import Localization, localize
from roundoff.methods import get_method
from roundoff.methods.registry import wait_for_kernels
from roundoff.metrics import condition_number, coordinate_scale, judge, near_boundary
from roundoff.truth import solve
from roundoff.truth.solver import ExactSolution

#: ``progress(done, total)``: a callback the CLI supplies (this module never prints).
Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Task:
    """One unit of work: one or more blocks of one family, in one data dtype, for the
    precisions that share it, for every method."""

    family: Family
    index: int
    block: int
    count: int
    dtype: str
    precisions: tuple[str, ...]
    methods: tuple[str, ...]
    instances: int | None
    localize: bool = False
    #: Further (sweep index, block, count) measured with the first in one batch.
    more: tuple[tuple[int, int, int], ...] = ()

    @property
    def key(self) -> str:
        """A file-name-safe identifier, unique within a sweep."""
        tail = f"__{len(self.more) + 1}" if self.more else ""
        return f"{self.family.name}__{self.dtype}__{self.index:04d}__{self.block:05d}{tail}"

    @property
    def parts(self) -> tuple[tuple[int, int, int], ...]:
        """Every (sweep index, block, count) of the task, in table order."""
        return ((self.index, self.block, self.count), *self.more)

    @property
    def cases(self) -> int:
        """Cases in the task."""
        return sum(c for _, _, c in self.parts)


def measure_block(task: Task) -> dict[str, npt.NDArray[Any]]:
    """The rows of one task: all its methods × precisions.

    Parameters
    ----------
    task : Task

    Returns
    -------
    dict of str to ndarray
        The results table's columns.
    """
    batches = [
        task.family.generate_block(task.dtype, i, b, c, task.instances) for i, b, c in task.parts
    ]
    batch = batches[0] if len(batches) == 1 else _joined(batches)
    # A sweep localizes the cases the report reads: those losing ≥ LOSS_BITS, and every
    # case of the families drawn in the where-the-bits-go figure (it plots medians).
    every = "where_figure" in task.family.roles
    cols = measure_batch(
        batch, task.dtype, task.precisions, task.methods, task.localize, localize_all=every
    )
    if len(batches) == 1:
        return cols
    # Back to the rows' order had each block been measured alone: block by block, and
    # within a block precision × method × case. (Every value is a function of its case
    # alone, so only the order changes.)
    n = batch.ranges.shape[0]
    starts = np.cumsum([0] + [b.ranges.shape[0] for b in batches])
    chunks = len(task.precisions) * len(task.methods)
    order = np.concatenate(
        [np.arange(lo, hi) + k * n for lo, hi in itertools.pairwise(starts) for k in range(chunks)]
    )
    return {k: v[order] for k, v in cols.items()}


def _joined(batches: Sequence[CaseBatch]) -> CaseBatch:
    """Blocks of one family and dtype as one batch (cases in block order)."""
    first = batches[0]
    return dataclasses.replace(
        first,
        values=np.concatenate([b.values for b in batches]),
        stations=np.concatenate([b.stations for b in batches]),
        ranges=np.concatenate([b.ranges for b in batches]),
        points=np.concatenate([b.points for b in batches]),
        case_ids=np.concatenate([b.case_ids for b in batches]),
    )


def measure_batch(
    batch: CaseBatch,
    dtype: str,
    precisions: Sequence[str],
    methods: Sequence[str],
    localize_errors: bool = False,
    localize_all: bool = True,
) -> dict[str, npt.NDArray[Any]]:
    """Measure every method × precision (all with data ``dtype``) on a batch of cases.

    Parameters
    ----------
    batch : CaseBatch
        N cases: float64 stations (rounded here to ``dtype``), ranges in ``dtype``.
    dtype : str
        The data dtype, float32 or float64.
    precisions : sequence of str
        Labels of :data:`roundoff.core.dtypes.PRECISIONS` with this data dtype.
    methods : sequence of str
        Method names (user specs ``package.module:function`` included).
    localize_errors : bool
        Also the columns of :data:`roundoff.harness.schema.WHERE_COLUMNS`.
    localize_all : bool
        For every case; otherwise only for those losing at least
        :data:`roundoff.localize.culprits.LOSS_BITS` (NaN for the others: the only
        cases the localization's verdicts read, about a third of a sweep's rows).

    Returns
    -------
    dict of str to ndarray
        The results table's columns, N × len(precisions) × len(methods) rows.
    """
    dt = float_dtype(dtype, argument="dtype")
    stations = batch.stations.astype(dt)
    truth = solve(stations, batch.ranges, dtype=dt)
    kappa = condition_number(stations, batch.ranges, truth)
    scale = coordinate_scale(stations, truth)
    band = near_boundary(truth, kappa, batch.ranges, scale)
    parts: list[dict[str, npt.NDArray[Any]]] = []
    for precision in precisions:
        compute = PRECISIONS[precision][1]
        for method in methods:
            sol = trilaterate(
                stations, batch.ranges, method=method, dtype=dt, compute_dtype=compute
            )
            j = judge(sol, truth, stations, kappa, band)
            loc = None
            if localize_errors:
                # NaN bits (judged by status) included.
                rows = None if localize_all else np.flatnonzero(~(j.bits_lost < LOSS_BITS))
                loc = _localized(
                    stations, batch.ranges, sol, truth, scale, rows, method, dt, compute
                )
            m = Measured(batch, method, precision, compute, sol, truth, kappa, band, j, loc)
            parts.append(row_values(m))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]} if parts else {}


def _localized(
    stations: npt.NDArray[Any],
    ranges: npt.NDArray[Any],
    sol: Solution,
    truth: ExactSolution,
    scale: npt.NDArray[Any],
    rows: npt.NDArray[np.intp] | None,
    method: str,
    dt: np.dtype[Any],
    compute: Any,
) -> Localization:
    """The localization of the cases ``rows`` (every case: None), NaN for the others
    (each case's values are the same as in a whole-batch call)."""
    # Replacements at the ends of the range overflow by design: flagged, not warned.
    if rows is None:
        with np.errstate(all="ignore"):
            return localize(
                stations, ranges, method=method, dtype=dt, compute_dtype=compute,
                truth=truth, solution=sol, scale=scale,
            )  # fmt: skip
    n = ranges.shape[0]
    if not rows.size:
        return Localization(np.full(n, np.nan), {}, {})
    part = Solution(
        sol.upper[rows], sol.lower[rows], sol.status[rows], sol.method, sol.dtype,
        sol.compute_dtype,
    )  # fmt: skip
    with np.errstate(all="ignore"):
        found = localize(
            stations[rows],
            ranges[rows],
            method=method,
            dtype=dt,
            compute_dtype=compute,
            truth=truth.take(rows),
            solution=part,
            scale=scale[rows],
        )

    def spread(values: npt.NDArray[Any]) -> npt.NDArray[Any]:
        out = np.full(n, np.nan)
        out[rows] = values
        return out

    return Localization(
        spread(found.e_u),
        {k: spread(v) for k, v in found.bits.items()},
        {k: spread(v) for k, v in found.fixed.items()},
    )


def measure_costs(
    methods: Sequence[str],
    n: int = 1 << 17,
    repeats: int = 3,
    seed: int = 0,
    slow_n: int = 1 << 9,
    progress: Progress | None = None,
) -> dict[str, dict[str, float]]:
    """Nanoseconds per solve of each method in float32 and float64, in this process.

    Parameters
    ----------
    methods : sequence of str
    n : int
        Well-shaped cases per timing.
    repeats : int
        The best of this many runs counts.
    seed : int
    slow_n : int
        Cases for expensive methods.
    progress : callable, optional
        ``progress(methods_done, methods)`` after each method.

    Returns
    -------
    dict
        method → {"float32": ns, "float64": ns}.
    """
    import time

    from roundoff.metrics.cost import counting_batch

    # The same well-shaped cases the operation counts are taken on, only more of them.
    st, rg = counting_batch("float64", n, seed)
    out: dict[str, dict[str, float]] = {}
    # The kernels are timed, not the numpy forms that answer while they compile.
    wait_for_kernels([m for m in methods if get_method(m).reference is not None])
    for m in methods:
        out[m] = {}
        k = slow_n if get_method(m).expensive else n
        for dtype in ("float32", "float64"):
            s, r = st[:k].astype(dtype), rg[:k].astype(dtype)
            best = float("inf")
            for _ in range(repeats):
                t0 = time.perf_counter()
                trilaterate(s, r, method=m, dtype=dtype)
                best = min(best, time.perf_counter() - t0)
            out[m][dtype] = best / k * 1e9
        if progress:
            progress(len(out), len(methods))
    return out
