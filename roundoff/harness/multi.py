"""The multi-station sweep: every family × n × sweep value × precision × solver.

For each block (family, n, sweep value, data dtype) the cases are drawn, every
solver runs in every precision it supports, and each is judged against the exact
minimizer of its own objective (computed once per objective and block) and against
the true point (RMSE vs the Cramér–Rao bound). Blocks are written one parquet file
each under ``out`` as they finish, with the configuration they belong to: an
interrupted sweep loses at most the block in progress, and a rerun reuses every
block whose configuration and code are unchanged.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from roundoff.cases.multistation import MultiCaseBatch, MultiFamily
from roundoff.core.dtypes import PRECISION_BITS, PRECISIONS
from roundoff.core.status import Status
from roundoff.harness.fingerprint import NOT_MEASURING, TRACKING_ONLY, code_fingerprint
from roundoff.harness.multi_truth import (
    _crb_sigma,
    _local_reference,
    _range_truth,
    _sides_of,
    _truth_for,
)
from roundoff.harness.pool import worker_pool
from roundoff.harness.store import BlockStore
from roundoff.metrics.multistation import crb, error_to_true, judge_multi
from roundoff.multi import get_multi_method, multi_method_names, multilaterate

#: Cases per block a per-row solver (scipy) is measured on.
PER_ROW_CASES = 20
_AMBIGUOUS = int(Status.AMBIGUOUS_SIDE)
#: Either flag that gives two candidates for the two sides of the stations' plane.
_TWO = _AMBIGUOUS | int(Status.COPLANAR_STATIONS)

SCHEMA = pa.schema(
    [
        ("family", pa.string()),
        ("regime", pa.string()),
        ("parameter", pa.string()),
        ("value", pa.float64()),
        ("n", pa.int32()),
        ("precision", pa.string()),
        ("method", pa.string()),
        ("objective", pa.string()),
        ("case", pa.int64()),
        ("status", pa.uint16()),
        ("truth_status", pa.uint16()),
        ("e_u", pa.float64()),
        ("bits_lost", pa.float64()),
        ("answered", pa.bool_()),
        ("status_ok", pa.bool_()),
        ("band", pa.bool_()),
        ("other_minimum", pa.bool_()),
        ("ambiguous", pa.bool_()),
        ("side_ok", pa.bool_()),
        ("err_true", pa.float64()),
        ("crb", pa.float64()),
        ("sigma", pa.float64()),
    ]
)


def _rows(
    batch: MultiCaseBatch,
    regime: str,
    prec: str,
    name: str,
    sol: Any,
    ts: Any,
    judged: dict[str, Any],
    other: Any,
    bound: Any,
    sides: Any,
) -> pa.Table:
    """One solver × precision's rows of :data:`SCHEMA` (``sides``: the range truth's
    statuses, whose side test decides ``ambiguous`` and ``side_ok``, and where its two
    candidates round to one point of the data dtype)."""
    cnt = sol.upper.shape[0]
    return pa.table(
        {
            "family": [batch.family] * cnt,
            "regime": [regime] * cnt,
            "parameter": [batch.parameter] * cnt,
            "value": np.full(cnt, batch.value),
            "n": np.full(cnt, batch.n, dtype=np.int32),
            "precision": [prec] * cnt,
            "method": [name] * cnt,
            "objective": [sol.objective] * cnt,
            "case": batch.ids[:cnt],
            "status": sol.status.astype(np.uint16),
            "truth_status": ts.astype(np.uint16),
            **{k: judged[k] for k in ("e_u", "bits_lost", "answered", "status_ok", "band")},
            "other_minimum": other,
            "ambiguous": (sides[0][:cnt] & _AMBIGUOUS) != 0,
            # Two candidates (either flag) where the truth has two; judged where the
            # answer counts (a lost case is a loss already) and the truth's two differ
            # in the data dtype.
            "side_ok": (((sol.status & _TWO) != 0) == ((sides[0][:cnt] & _TWO) != 0))
            | ~judged["answered"]
            | (sides[1][:cnt] & ((sides[0][:cnt] & _TWO) != 0)),
            "err_true": error_to_true(sol.upper, sol.lower, batch.point[:cnt]),
            "crb": bound[:cnt],
            "sigma": batch.sigma[:cnt],
        },
        schema=SCHEMA,
    )


def measure_block(
    batch: MultiCaseBatch, regime: str, methods: Sequence[str], precisions: Sequence[str]
) -> pa.Table:
    """Every solver × precision on one block of cases, judged.

    Parameters
    ----------
    batch : MultiCaseBatch
        Cases in one data dtype (stations float64 holding the rounded values).
    regime : str
        The family's regime label.
    methods : sequence of str
        Solver names.
    precisions : sequence of str
        Precision labels whose data dtype is the batch's.

    Returns
    -------
    pyarrow.Table
        One row per case × solver × precision (:data:`SCHEMA`).
    """
    return measure_blocks([batch], regime, methods, precisions)[0]


def _solve_all(
    batches: Sequence[MultiCaseBatch],
    methods: Sequence[str],
    precisions: Sequence[str],
    data: str,
    weighted: bool,
) -> list[Any]:
    """Every solver × precision (of the blocks' data dtype) called once on all the blocks'
    cases: (precision, name, method, cases per block, solution); where the family's
    anchors differ, the solvers that weigh only."""
    sizes = [b.stations.shape[0] for b in batches]
    solved = []
    for prec in precisions:
        dt, cdt = PRECISIONS[prec]
        if dt != data:
            continue
        for name in methods:
            m = get_multi_method(name)
            if cdt not in m.compute_dtypes or (weighted and not m.weighted):
                continue
            counts = [min(PER_ROW_CASES, c) if m.per_row else c for c in sizes]
            pick = list(zip(batches, counts, strict=True))
            st_all = np.concatenate([b.stations[:k] for b, k in pick])
            rg_all = np.concatenate([b.ranges[:k] for b, k in pick])
            sg_all = np.concatenate([b.station_sigma[:k] for b, k in pick])
            sol_all = multilaterate(
                st_all, rg_all, method=m, dtype=dt, compute_dtype=cdt, sigma=sg_all
            )
            solved.append((prec, name, m, counts, sol_all))
    return solved


def measure_blocks(
    batches: Sequence[MultiCaseBatch],
    regime: str | Sequence[str],
    methods: Sequence[str],
    precisions: Sequence[str],
) -> list[pa.Table]:
    """:func:`measure_block` for several blocks of one n and data dtype (of one family or
    several, all weighted or none), each solver called once on all their cases (a call's
    fixed costs dominate a small block: an iterative solver's Python loop runs as long as
    its slowest case; every answer is a function of its own case, so each block's table
    is the same).

    Parameters
    ----------
    batches : sequence of MultiCaseBatch
        Same number of stations and data dtype; anchors all alike or all not.
    regime : str or sequence of str
        The families' regime labels: one for all, or one per batch.
    methods, precisions
        As for :func:`measure_block`.

    Returns
    -------
    list of pyarrow.Table
        One per batch, as :func:`measure_block` gives it.
    """
    data = str(batches[0].ranges.dtype)
    regimes = [regime] * len(batches) if isinstance(regime, str) else list(regime)
    caches: list[dict[str, Any]] = [{} for _ in batches]
    bounds = [crb(b.stations, b.point, _crb_sigma(b)) for b in batches]
    weighted = batches[0].anchor_noise is not None
    parts: list[list[pa.Table]] = [[] for _ in batches]
    sizes = [b.stations.shape[0] for b in batches]
    solved = _solve_all(batches, methods, precisions, data, weighted)
    # Every answer a range solver gave is a start for the range truth (a solver that
    # found a lower certified minimum than the truth's own starts makes it the truth).
    # Its side test says, for every solver's rows, whether the side is identifiable.
    sides = []
    for j, batch in enumerate(batches):
        caches[j]["range"] = _range_truth(batch, data, j, sizes, solved)
        sides.append(_sides_of(caches[j]["range"]))
    for prec, name, m, counts, sol_all in solved:
        dt = PRECISIONS[prec][0]
        start = 0
        for j, (batch, k) in enumerate(zip(batches, counts, strict=True)):
            sol = _slice_solution(sol_all, start, start + k)
            start += k
            st, rg = batch.stations[:k], batch.ranges[:k]
            ref = _truth_for(batch, dt, sol.objective, caches[j], sol.triple)
            pairs = ref.to_float64_pair()
            if m.per_row:
                pairs = tuple((h[:k], lo[:k]) for h, lo in pairs)
            ts = np.asarray(ref.status).reshape(-1)[:k]
            other = np.zeros(k, dtype=bool)
            if sol.objective == "range":
                sg = batch.station_sigma[:k] if weighted else None
                pairs, other = _local_reference(st, rg, sol, pairs, ts, dt, prec, sg)
            judged = judge_multi(
                sol.upper,
                sol.lower,
                sol.status,
                pairs,
                ts,
                st,
                int(PRECISION_BITS[prec]),
                nearest=sol.objective == "triple",
            )
            parts[j].append(
                _rows(batch, regimes[j], prec, name, sol, ts, judged, other, bounds[j], sides[j])
            )
    return [pa.concat_tables(p) if p else SCHEMA.empty_table() for p in parts]


def _slice_solution(sol: Any, lo: int, hi: int) -> Any:
    """Cases lo..hi of a multi-station solution."""
    cut = {k: getattr(sol, k)[lo:hi] for k in ("upper", "lower", "status")}
    return dataclasses.replace(sol, **cut, triple=None if sol.triple is None else sol.triple[lo:hi])


def multi_fingerprint() -> str:
    """The code hash multi-station blocks are current for.

    Returns
    -------
    str
        16 hex digits over every measuring module (trilateration ones included: the
        ``best_triple`` solver runs through them).
    """
    return code_fingerprint(NOT_MEASURING | TRACKING_ONLY)


def run_multi(
    families: Sequence[MultiFamily],
    out: Path,
    *,
    methods: Sequence[str] | None = None,
    precisions: Sequence[str] = tuple(PRECISIONS),
    instances: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    workers: int | None = None,
    stored_only: bool = False,
    executor: Executor | None = None,
) -> pa.Table:
    """The sweep over every block, reusing the current ones found in ``out``.

    Parameters
    ----------
    families : sequence of MultiFamily
    out : Path
        The store's folder (created; a non-empty folder must be a roundoff store).
    methods : sequence of str, optional
        Default every registered solver.
    precisions : sequence of str
    instances : int, optional
        Cases per block (default each family's).
    progress : callable, optional
        ``progress(done, total)`` after each block.
    workers : int, optional
        Processes measuring blocks (default all cores; 1 measures in this process).
    stored_only : bool
        Measure nothing: ValueError where a block is not stored for this configuration.
    executor : concurrent.futures.Executor, optional
        Workers to measure on (left running); default a process pool of ``workers``.

    Returns
    -------
    pyarrow.Table
        Every block's rows.
    """
    names = list(methods or multi_method_names())
    config = {
        "kind": "multi-station",
        "methods": names,
        "precisions": list(precisions),
        "instances": instances,
        "code": multi_fingerprint(),
        "families": sorted(
            {json.dumps(fam.__dict__, sort_keys=True, default=str) for fam in families}
        ),
    }
    tasks = [
        (fam, n, i, dt)
        for fam in families
        for n in fam.stations
        for i in range(len(fam.values))
        for dt in dict.fromkeys(PRECISIONS[p][0] for p in precisions)
    ]
    keys = [f"{fam.name}-n{n}-{i}-{dt}" for fam, n, i, dt in tasks]
    disk = BlockStore(out, config)
    try:
        tables = disk.kept_blocks(dict.fromkeys(keys), True, not stored_only, None)
        pending = [k for k in range(len(tasks)) if keys[k] not in tables]
        if stored_only and pending:
            raise ValueError(f"{out}: {len(pending)} of {len(tasks)} blocks are not stored")
        done = len(tasks) - len(pending)
        if progress:
            progress(done, len(tasks))

        def keep(k: int, table: pa.Table) -> None:
            nonlocal done
            disk.record_block(keys[k], table)  # on disk whole or not at all, checksummed
            tables[keys[k]] = table
            done += 1
            if progress:
                progress(done, len(tasks))

        jobs = _grouped(tasks, pending, instances, names, tuple(precisions))
        n_workers = min(workers or os.cpu_count() or 1, max(len(jobs), 1))
        if executor is None and n_workers == 1:
            for ks, job in jobs:
                for k, table in zip(ks, _measure_task(job), strict=True):
                    keep(k, table)
        else:
            with contextlib.ExitStack() as own:
                pool = executor or own.enter_context(worker_pool(n_workers))
                futures = {pool.submit(_measure_task, job): ks for ks, job in jobs}
                for fut in as_completed(futures):
                    for k, table in zip(futures[fut], fut.result(), strict=True):
                        keep(k, table)
        ordered = [tables[k] for k in keys]
        table = pa.concat_tables(ordered) if ordered else SCHEMA.empty_table()
        disk.finish(None, results=False)
    finally:
        disk.close()
    return table


#: Cases at most measured in one call of each solver (several blocks of one n and data
#: dtype, across families; a block is stored on its own all the same). Across families
#: rather than within one: gauss_newton's and newton's Python loops, whose iterations run
#: as long as a call's slowest case, were 44 of a report's 168 single-core seconds of
#: multi-station sweep in 64 calls per solver and precision; a few thousand cases a call
#: keep the two workers' shares even.
GROUP_CASES = 2000


def _grouped(
    tasks: Sequence[tuple[Any, ...]],
    pending: Sequence[int],
    instances: int | None,
    names: Sequence[str],
    precisions: tuple[str, ...],
) -> list[tuple[list[int], tuple[Any, ...]]]:
    """The pending blocks as jobs: blocks of one (n, dtype, weighted or not) together, in
    the tasks' order, up to GROUP_CASES cases (each job: its block numbers and what the
    worker needs)."""
    jobs: list[tuple[list[int], tuple[Any, ...]]] = []
    by: dict[tuple[int, str, bool], list[int]] = {}
    for k in pending:
        fam, n, _, dt = tasks[k]
        by.setdefault((n, dt, bool(fam.anchor_noise)), []).append(k)
    for (n, dt, _), ks in by.items():
        group: list[int] = []
        cases = 0
        for k in ks:
            size = tasks[k][0].instances if instances is None else instances
            if group and cases + size > GROUP_CASES:
                jobs.append(_job(tasks, group, n, dt, instances, names, precisions))
                group, cases = [], 0
            group.append(k)
            cases += size
        if group:
            jobs.append(_job(tasks, group, n, dt, instances, names, precisions))
    return jobs


def _job(
    tasks: Sequence[tuple[Any, ...]],
    group: list[int],
    n: int,
    dt: str,
    instances: int | None,
    names: Sequence[str],
    precisions: tuple[str, ...],
) -> tuple[list[int], tuple[Any, ...]]:
    """One job of :func:`_grouped`: its block numbers, and (family, sweep index) of each."""
    members = tuple((tasks[k][0], tasks[k][2]) for k in group)
    return group, (members, n, dt, instances, tuple(names), precisions)


def _measure_task(job: tuple[Any, ...]) -> list[pa.Table]:
    """Blocks of :func:`run_multi` (a top-level function: it runs in a worker)."""
    members, n, dt, instances, names, precisions = job
    batches = [fam.generate(dt, n, i, instances) for fam, i in members]
    return measure_blocks(batches, [fam.regime for fam, _ in members], names, precisions)
