"""The measuring instrument: sweeps of families × methods × precisions against the truth.

Work is split into blocks of cases (:data:`roundoff.cases.BLOCK`, each with
its own seed) and run on any ``concurrent.futures.Executor`` — by default a
process pool over all cores. With an output folder, every finished block is
written atomically as a Parquet file, so an interrupted sweep continues with
``resume=True`` and the final table equals an uninterrupted run's.

This module computes and persists tables; it never prints (progress is a
callback the CLI supplies).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, Future, as_completed
from pathlib import Path
from typing import Any

import numpy.typing as npt
import pyarrow as pa

from roundoff.api import trilaterate
from roundoff.cases import Family, load_families
from roundoff.core.dtypes import PRECISIONS
from roundoff.harness import store
from roundoff.harness.measure import Progress, Task, measure_block
from roundoff.harness.pool import worker_pool
from roundoff.harness.schema import LOCALIZED_SCHEMA, SCHEMA, to_table
from roundoff.methods import get_method, method_names
from roundoff.methods.registry import wait_for_kernels
from roundoff.multi.lowest import compile_kernels as compile_multi_kernels


def plan(
    families: Iterable[Family | str],
    methods: Sequence[str] | None = None,
    precisions: Sequence[str] = tuple(PRECISIONS),
    instances: int | None = None,
    localize_errors: bool = False,
) -> list[Task]:
    """The tasks of a sweep, in the deterministic order of the final table.

    Parameters
    ----------
    families : iterable of Family or str
        Families, or names of shipped ones.
    methods : sequence of str, optional
        Default every registered one not marked expensive.
    precisions : sequence of str
        Labels of :data:`roundoff.core.dtypes.PRECISIONS`.
    instances : int, optional
        Cases per sweep value (default each file's).
    localize_errors : bool
        Record where the errors come from.

    Returns
    -------
    list of Task
        One per block × data dtype (a family's ``dtypes`` only); unknown names
        raise ValueError.
    """
    known = None
    fams: list[Family] = []
    for f in families:
        if isinstance(f, str):
            known = known or load_families()
            if f not in known:
                raise ValueError(f"unknown family {f!r}; known: {', '.join(sorted(known))}")
            fams.append(known[f])
        else:
            fams.append(f)
    names = tuple(method_names(expensive=False) if methods is None else methods)
    for m in names:
        get_method(m)  # raises for unknown names; imports user-supplied ones
    for p in precisions:
        if p not in PRECISIONS:
            raise ValueError(f"unknown precision {p!r}; known: {', '.join(PRECISIONS)}")
    by_dtype: dict[str, list[str]] = {}
    for p in precisions:
        by_dtype.setdefault(PRECISIONS[p][0], []).append(p)
    tasks = []
    for fam in fams:
        for dtype, precs in by_dtype.items():
            if dtype not in fam.dtypes:
                continue
            # Small blocks (a quick sweep's few cases per value) are measured together,
            # up to GROUP_CASES at a time: a batch's fixed costs dominate below that.
            group: list[tuple[int, int, int]] = []
            for part in fam.blocks(instances):
                if group and sum(c for _, _, c in group) + part[2] > GROUP_CASES:
                    tasks.append(_task(fam, group, dtype, precs, names, instances, localize_errors))
                    group = []
                group.append(part)
            if group:
                tasks.append(_task(fam, group, dtype, precs, names, instances, localize_errors))
    return tasks


#: Cases at most in one task made of several blocks (one block of BLOCK cases is alone).
GROUP_CASES = 500


def _task(
    fam: Family,
    group: list[tuple[int, int, int]],
    dtype: str,
    precs: list[str],
    names: tuple[str, ...],
    instances: int | None,
    localize_errors: bool,
) -> Task:
    (index, block, count), *more = group
    return Task(
        fam, index, block, count, dtype, tuple(precs), names, instances, localize_errors,
        tuple(more),
    )  # fmt: skip


def run(
    families: Iterable[Family | str],
    methods: Sequence[str] | None = None,
    precisions: Sequence[str] = tuple(PRECISIONS),
    *,
    instances: int | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    executor: Executor | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    localize_errors: bool = False,
    restart_if_changed: bool = False,
    notice: Callable[[str], None] | None = None,
    results: bool = True,
    stored_only: bool = False,
) -> pa.Table:
    """Measure every method × precision on every case of the families.

    With ``out``, every finished block is written atomically with its SHA-256 in
    the manifest; on ``resume`` a block missing from the manifest, differing from
    its checksum, unreadable or of the wrong size is measured again (``notice``
    says so). A lock file refuses a second sweep into the same folder; a new
    configuration removes the old blocks and results first; the final table is
    written atomically and the manifest then marked complete.

    Parameters
    ----------
    families, methods, precisions, instances, localize_errors
        As for :func:`plan`.
    out : str or Path, optional
        Folder for per-block Parquet files and the final ``results.parquet``.
    resume : bool
        Keep the blocks already there (the configuration must match).
    executor : concurrent.futures.Executor, optional
        E.g. a Dask client's ``get_executor()``; default a process pool.
    workers : int, optional
        Processes of the default pool (all cores); 1 runs in this process.
    progress : callable, optional
        ``progress(cases_done, cases_total)`` as blocks finish.
    restart_if_changed : bool
        With ``resume``, a folder holding another sweep's blocks is emptied and
        measured anew instead of raising ValueError (a cache's behaviour).
    notice : callable, optional
        ``notice(text)`` for blocks measured again.
    results : bool
        With ``out``, also write the concatenated ``results.parquet`` (a report's cache
        keeps only the blocks: the concatenation would double its size on disk).
    stored_only : bool
        Read the blocks stored in ``out`` and measure nothing: ValueError where one is
        missing or not of this configuration (implies ``resume``, not
        ``restart_if_changed``).

    Returns
    -------
    pyarrow.Table
        One row per case × method × precision (:data:`SCHEMA`, or
        :data:`LOCALIZED_SCHEMA`).
    """
    names = list(method_names(expensive=False) if methods is None else methods)
    tasks = plan(families, names, precisions, instances, localize_errors)
    total = sum(t.cases for t in tasks)
    if stored_only and out is None:
        raise ValueError("stored_only needs the folder the blocks are stored in (out)")
    disk = store.SweepStore(Path(out), tasks, names, precisions) if out is not None else None
    restart = restart_if_changed and not stored_only
    done = disk.kept(tasks, resume or stored_only, restart, notice) if disk is not None else {}
    pending = [t for t in tasks if t.key not in done]
    if stored_only and pending:
        disk.close()  # type: ignore[union-attr]  # out is given
        raise ValueError(
            f"{out}: {len(pending)} of {len(tasks)} blocks of this sweep are not stored "
            "(nothing was measured)"
        )
    finished = sum(t.cases for t in tasks if t.key in done)
    if progress:
        progress(finished, total)

    def record(task: Task, columns: dict[str, npt.NDArray[Any]]) -> None:
        nonlocal finished
        table = to_table(columns)
        if disk is not None:
            disk.record(task, table)
        done[task.key] = table
        finished += task.cases
        if progress:
            progress(finished, total)

    try:
        _measure_pending(pending, record, executor, workers)
        empty = (LOCALIZED_SCHEMA if localize_errors else SCHEMA).empty_table()
        table = pa.concat_tables([done[t.key] for t in tasks]) if tasks else empty
        if disk is not None:
            disk.finish(table, results)
    finally:
        if disk is not None:
            disk.close()
    return table


#: First-compile seconds per compiled method (both dtypes and trilaterate's one pass;
#: measured one process each on an empty cache, this machine), to share the compiling
#: evenly between processes; unknown methods weigh 5.
#: The multi-station solvers' kernels, as a name :func:`kernel_shares` and
#: :func:`warm_kernels` take beside the methods'.
MULTI_KERNELS = "multi-station kernels"
#: The tracking filters' compiled EKF, likewise.
TRACKING_KERNELS = "tracking kernels"

# Seconds of compiling (one core, empty cache, numba 0.68, LLVM inlining the arithmetic;
# measured 2026-12-18):
# weights for splitting the warm-up between processes, from `python -m
# benchmarks.compile_seconds`.
_COMPILE_SECONDS = {
    "certified": 30,
    "compensated": 19,
    "stable": 11,
    "kahan": 8,
    "formula12": 7,
    "naive": 6,
    MULTI_KERNELS: 45,
    TRACKING_KERNELS: 19,
    "frame": 3,
    "manolakis": 3,
}


def kernel_shares(methods: Sequence[str], parts: int) -> list[list[str]]:
    """The compiled methods among ``methods`` (and :data:`MULTI_KERNELS` if named), split
    into ``parts`` groups of about equal compile time (heaviest first, each to the
    lightest group so far).

    Parameters
    ----------
    methods : sequence of str
    parts : int

    Returns
    -------
    list of list of str
        Non-empty groups only.
    """
    known = set(method_names())
    compiled = [m for m in methods if m in known and get_method(m).reference is not None]
    compiled += [k for k in (MULTI_KERNELS, TRACKING_KERNELS) if k in methods]
    groups: list[list[str]] = [[] for _ in range(max(parts, 1))]
    load = [0.0] * len(groups)
    for m in sorted(compiled, key=lambda m: (-_COMPILE_SECONDS.get(m, 5), m)):
        k = load.index(min(load))
        groups[k].append(m)
        load[k] += _COMPILE_SECONDS.get(m, 5)
    return [g for g in groups if g]


def warm_kernels(methods: Sequence[str]) -> None:
    """Compile (or load from the cache) the kernels of ``methods``: float32, float64 and
    mixed, the general path and trilaterate's one pass, on a few generic cases.

    Parameters
    ----------
    methods : sequence of str
        Registered method names, and :data:`MULTI_KERNELS` for the multi-station ones.
    """
    if MULTI_KERNELS in methods:
        compile_multi_kernels()
    if TRACKING_KERNELS in methods:
        from roundoff.tracking.filters import compile_kernels as compile_tracking_kernels

        compile_tracking_kernels()
    methods = [m for m in methods if m not in (MULTI_KERNELS, TRACKING_KERNELS)]
    wait_for_kernels([m for m in methods if get_method(m).reference is not None])
    batch = load_families()["generic"].generate("float64", instances=8)
    for m in methods:
        for dt, cdt in (("float32", None), ("float64", None), ("float32", "float64")):
            st = batch.stations.astype(dt)
            trilaterate(st, batch.ranges.astype(dt), method=m, dtype=dt, compute_dtype=cdt)
            trilaterate(batch.stations, batch.ranges, method=m, dtype=dt, compute_dtype=cdt)


def warm_in_processes(parts: int = 2, timeout: float = 600.0) -> None:
    """Compile (or load) every kernel in ``parts`` processes at once, the methods and the
    multi-station kernels split by their measured compile times (:func:`kernel_shares`),
    into the on-disk cache every later process loads them from.

    Parameters
    ----------
    parts : int
        Processes (the machine's cores, say).
    timeout : float
        Seconds to wait for each.
    """
    import subprocess
    import sys

    code = "import sys; from roundoff.harness.run import warm_kernels; warm_kernels(sys.argv[1:])"
    procs = [
        subprocess.Popen([sys.executable, "-c", code, *group])
        for group in kernel_shares([*method_names(), MULTI_KERNELS, TRACKING_KERNELS], parts)
    ]
    for p in procs:
        p.wait(timeout=timeout)


def warm_pool(pool: Executor, methods: Sequence[str], workers: int) -> None:
    """Compile (or load) the kernels of ``methods`` and the multi-station ones on a pool:
    each of ``workers`` tasks a share (:func:`kernel_shares`) into the on-disk cache,
    which every worker then loads the others' from instead of compiling them all.

    Parameters
    ----------
    pool : concurrent.futures.Executor
    methods : sequence of str
        Registered method names (the compiled ones are warmed).
    workers : int
        The pool's processes.
    """
    names = [*methods, MULTI_KERNELS]
    for job in [pool.submit(warm_kernels, g) for g in kernel_shares(names, workers)]:
        job.result()


def _measure_pending(
    pending: list[Task],
    record: Callable[[Task, dict[str, npt.NDArray[Any]]], None],
    executor: Executor | None,
    workers: int | None,
) -> None:
    """Measure the tasks not yet done, in this process or on the executor."""
    if not pending:
        return
    n_workers = workers or os.cpu_count() or 1
    if executor is None and n_workers == 1:
        for t in pending:
            record(t, measure_block(t))
    else:
        own = executor is None
        pool = executor or worker_pool(n_workers)
        if own:
            warm_pool(pool, sorted({m for t in pending for m in t.methods}), n_workers)
        try:
            futures: dict[Future[dict[str, npt.NDArray[Any]]], Task] = {
                pool.submit(measure_block, t): t for t in pending
            }
            for fut in as_completed(futures):
                record(futures[fut], fut.result())
        finally:
            if own:
                pool.shutdown(wait=True, cancel_futures=True)
