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

import json
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from roundoff.api import trilaterate
from roundoff.cases import CaseBatch, Family, load_families
from roundoff.dtypes import float_dtype
from roundoff.methods import get_method, method_names
from roundoff.metrics import (
    bits_of_error,
    condition_number,
    coordinate_scale,
    judge,
    near_boundary,
)
from roundoff.trace import FIXABLE, MEASURED, localize
from roundoff.truth import solve

#: The three precision schemes: label → (data dtype, compute dtype).
PRECISIONS: dict[str, tuple[str, str]] = {
    "float32": ("float32", "float32"),
    "float64": ("float64", "float64"),
    "mixed": ("float32", "float64"),
}

#: Columns of a results table, in order.
SCHEMA = pa.schema(
    [
        ("family", pa.string()),
        ("parameter", pa.string()),
        ("value", pa.float64()),
        ("case_id", pa.int64()),
        ("seed", pa.int64()),
        ("method", pa.string()),
        ("precision", pa.string()),
        ("dtype", pa.string()),
        ("compute_dtype", pa.string()),
        ("e_u", pa.float64()),
        ("bits_lost", pa.float64()),
        ("bits_of_error", pa.float64()),
        ("kappa", pa.float64()),
        ("rho", pa.float64()),
        ("status", pa.uint8()),
        ("truth_status", pa.uint8()),
        # DESIGN §7's rule: no answer where the exact problem has one (a total loss).
        ("lost", pa.bool_()),
        # The exact problem lies within rounding of a status boundary (metrics.near_boundary).
        ("in_band", pa.bool_()),
    ]
)

#: Columns a localized sweep adds (:func:`roundoff.trace.localize`): bits lost by each
#: named intermediate, and the final e_u with that intermediate exact; NaN where the
#: evaluation does not have it.
WHERE_FIELDS = [pa.field(f"bits_{k}", pa.float32()) for k in MEASURED] + [
    pa.field(f"fixed_{k}", pa.float32()) for k in FIXABLE
]
LOCALIZED_SCHEMA = pa.schema([*SCHEMA, *WHERE_FIELDS])


#: ``progress(done, total)``: a callback the CLI supplies (this module never prints).
Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Task:
    """One unit of work: a block of one family, in one data dtype, for the precisions
    that share it, for every method."""

    family: Family
    index: int
    block: int
    count: int
    dtype: str
    precisions: tuple[str, ...]
    methods: tuple[str, ...]
    instances: int | None
    localize: bool = False

    @property
    def key(self) -> str:
        """A file-name-safe identifier, unique within a sweep."""
        return f"{self.family.name}__{self.dtype}__{self.index:04d}__{self.block:05d}"


def measure_block(task: Task) -> dict[str, npt.NDArray[Any]]:
    """Rows of one task as columns (numpy arrays): all methods × its precisions."""
    batch = task.family.generate_block(
        task.dtype, task.index, task.block, task.count, task.instances
    )
    return measure_batch(batch, task.dtype, task.precisions, task.methods, task.localize)


def measure_batch(
    batch: CaseBatch,
    dtype: str,
    precisions: Sequence[str],
    methods: Sequence[str],
    localize_errors: bool = False,
) -> dict[str, npt.NDArray[Any]]:
    """Measure every method × precision (all with data ``dtype``) on a batch of cases.

    ``localize_errors``: also the columns of :data:`WHERE_FIELDS`.
    """
    dt = float_dtype(dtype, argument="dtype")
    stations = batch.stations.astype(dt)
    truth = solve(stations, batch.ranges, dtype=dt)
    kappa = condition_number(stations, batch.ranges, truth)
    band = near_boundary(truth, kappa, batch.ranges, coordinate_scale(stations, truth))
    schema = LOCALIZED_SCHEMA if localize_errors else SCHEMA
    cols: dict[str, list[npt.NDArray[Any]]] = {f.name: [] for f in schema}
    n = batch.ranges.shape[0]
    for precision in precisions:
        compute = PRECISIONS[precision][1]
        for method in methods:
            sol = trilaterate(
                stations, batch.ranges, method=method, dtype=dt, compute_dtype=compute
            )
            j = judge(sol, truth, stations, kappa, band)
            herbie_bits = np.where(j.lost, 8.0 * sol.dtype.itemsize, bits_of_error(sol, truth))
            values = {
                "family": np.full(n, batch.family, dtype=object),
                "parameter": np.full(n, batch.parameter, dtype=object),
                "value": batch.values,
                "case_id": batch.case_ids.astype(np.int64),
                "seed": np.full(n, batch.seed, dtype=np.int64),
                "method": np.full(n, method, dtype=object),
                "precision": np.full(n, precision, dtype=object),
                "dtype": np.full(n, str(dt), dtype=object),
                "compute_dtype": np.full(n, compute, dtype=object),
                "e_u": j.e_u,
                "bits_lost": j.bits_lost,
                "bits_of_error": np.where(j.by_status, np.nan, herbie_bits),
                "kappa": kappa,
                "rho": j.rho,
                "status": sol.status,
                "truth_status": truth.status,
                "lost": j.lost,
                "in_band": band,
            }
            if localize_errors:
                # Replacements at the ends of the range overflow by design: flagged, not warned.
                with np.errstate(all="ignore"):
                    loc = localize(
                        stations,
                        batch.ranges,
                        method=method,
                        dtype=dt,
                        compute_dtype=compute,
                        truth=truth,
                        solution=sol,
                    )
                nan = np.full(n, np.nan, dtype=np.float32)
                for k in MEASURED:
                    values[f"bits_{k}"] = loc.bits.get(k, nan).astype(np.float32)
                for k in FIXABLE:
                    values[f"fixed_{k}"] = loc.fixed.get(k, nan).astype(np.float32)
            for k, v in values.items():
                cols[k].append(np.asarray(v))
    return {k: np.concatenate(v) for k, v in cols.items()}


def measure_costs(
    methods: Sequence[str],
    n: int = 1 << 17,
    repeats: int = 3,
    seed: int = 0,
    slow_n: int = 1 << 9,
    progress: Progress | None = None,
) -> dict[str, dict[str, float]]:
    """Nanoseconds per solve of each method in float32 and float64 (best of ``repeats``)
    on ``n`` well-shaped cases (``slow_n`` for expensive methods), in this process;
    ``progress(methods_done, methods)`` after each method."""
    import time

    from roundoff.cost import counting_batch

    # The same well-shaped cases the operation counts are taken on, only more of them.
    st, rg = counting_batch("float64", n, seed)
    out: dict[str, dict[str, float]] = {}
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


def to_table(columns: dict[str, npt.NDArray[Any]]) -> pa.Table:
    """A results table (:data:`SCHEMA`, or :data:`LOCALIZED_SCHEMA` when the columns
    have the localization) from columns."""
    schema = LOCALIZED_SCHEMA if WHERE_FIELDS[0].name in columns else SCHEMA
    return pa.table({f.name: pa.array(columns[f.name], type=f.type) for f in schema}, schema=schema)


def plan(
    families: Iterable[Family | str],
    methods: Sequence[str] | None = None,
    precisions: Sequence[str] = tuple(PRECISIONS),
    instances: int | None = None,
    localize_errors: bool = False,
) -> list[Task]:
    """The tasks of a sweep, in the deterministic order of the final table."""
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
            for index, block, count in fam.blocks(instances):
                tasks.append(
                    Task(
                        fam,
                        index,
                        block,
                        count,
                        dtype,
                        tuple(precs),
                        names,
                        instances,
                        localize_errors,
                    )
                )
    return tasks


def _checksum(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def _read_manifest(path: Path) -> dict[str, Any] | None:
    """The previous sweep's manifest; an unreadable one counts as another configuration."""
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {"unreadable": True}
    return data if isinstance(data, dict) else {"unreadable": True}


def _block_problem(path: Path, recorded: str | None, task: Task) -> str | None:
    """Why a block on disk may not be used for ``task`` (None: it may)."""
    if recorded is None:
        return "no checksum in the manifest (written by another run)"
    try:
        if _checksum(path) != recorded:
            return "checksum differs from the manifest (corrupt or substituted)"
        t = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        return f"unreadable ({type(exc).__name__})"
    n = task.count * len(task.precisions) * len(task.methods)
    if t.num_rows != n:
        return f"holds {t.num_rows} rows, expected {n}"
    return None


def _remove_stale_tmp(folder: Path) -> None:
    """Temporary files of a killed write (the lock is held: no write of ours is running)."""
    for pattern in (".*.tmp", "chunks/.*.tmp"):
        for p in folder.glob(pattern):
            p.unlink(missing_ok=True)


class _Lock:
    """An exclusive lock file: a second sweep into the same folder is refused while the
    first runs; a lock left by a killed process (its pid gone) is taken over."""

    def __init__(self, path: Path) -> None:
        self.path = path
        for _ in range(2):
            try:
                fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                if self._holder_alive():
                    raise ValueError(
                        f"{path.parent}: another sweep is writing into this folder "
                        f"(pid {path.read_text().strip() or '?'}); wait for it or use another --out"
                    ) from None
                path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as f:
                f.write(str(os.getpid()))
            return
        raise ValueError(f"{path.parent}: cannot take the sweep lock")

    def _holder_alive(self) -> bool:
        try:
            pid = int(self.path.read_text().strip())
        except (OSError, ValueError):
            return False
        if pid == os.getpid():
            return True
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def release(self) -> None:
        self.path.unlink(missing_ok=True)


def _write_atomically(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)  # atomic on POSIX: a reader sees the old file or the new one


#: Modules whose code does not change a measurement (reading and rendering results).
_NOT_MEASURING = {
    "cli.py",
    "cost.py",
    "errors_report.py",
    "fuzz.py",
    "propagation.py",
    "recommend.py",
    "results.py",
    "strategies.py",
    "where.py",
}


def code_fingerprint() -> str:
    """A hash of the source of every module a measurement depends on: blocks written by
    other code are not current, whatever their configuration (no stale numbers)."""
    import hashlib

    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root)
        if rel.parts[0] == "report" or str(rel) in _NOT_MEASURING:
            continue
        h.update(str(rel).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _manifest(
    tasks: list[Task], methods: Sequence[str], precisions: Sequence[str]
) -> dict[str, Any]:
    def content(f: Family) -> str:
        # What the family contains, not the path it was read from.
        d = asdict(f)
        d.pop("source", None)
        return json.dumps(d, sort_keys=True)

    return {
        "families": sorted({content(t.family) for t in tasks}),
        "methods": list(methods),
        "precisions": list(precisions),
        "instances": tasks[0].instances if tasks else None,
        "localize": tasks[0].localize if tasks else False,
        # Blocks written by a version with other columns are not current.
        "columns": (LOCALIZED_SCHEMA if tasks and tasks[0].localize else SCHEMA).names,
        "tasks": len(tasks),
        "code": code_fingerprint(),
    }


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
) -> pa.Table:
    """Measure every method × precision on every case of the families.

    Returns one row per case × method × precision (:data:`SCHEMA`). ``out``:
    folder for per-block Parquet files and the final ``results.parquet``;
    ``resume``: keep the blocks already there (the sweep's configuration must
    match). ``executor``: any ``concurrent.futures.Executor`` (e.g. a Dask
    client's ``get_executor()``); default a process pool of ``workers``
    processes (all cores), or in-process when ``workers == 1``.
    ``progress(cases_done, cases_total)`` is called as blocks finish.
    ``localize_errors``: also record where each error comes from
    (:data:`LOCALIZED_SCHEMA`, see :func:`roundoff.trace.localize`).
    ``restart_if_changed``: with ``resume``, a folder holding another sweep's blocks
    is emptied and measured anew instead of raising ValueError (a cache's behaviour).

    Integrity: every block's SHA-256 is recorded in the manifest as it is written; on
    ``resume`` a block that is missing from the manifest, differs from its checksum,
    cannot be read or has the wrong size is measured again (``notice(text)`` says so).
    A lock file refuses a second sweep into the same folder; a new configuration
    removes the old blocks and results first; the final table is written atomically
    and the manifest then marked complete.
    """
    names = list(method_names(expensive=False) if methods is None else methods)
    tasks = plan(families, names, precisions, instances, localize_errors)
    total = sum(t.count for t in tasks)
    chunk_dir: Path | None = None
    done: dict[str, pa.Table] = {}
    sums: dict[str, str] = {}
    lock: _Lock | None = None
    if out is not None:
        out_dir = Path(out)
        if out_dir.exists() and not out_dir.is_dir():
            raise ValueError(f"{out_dir}: --out must be a folder, and this is a file")
        chunk_dir = out_dir / "chunks"
        chunk_dir.mkdir(parents=True, exist_ok=True)
        lock = _Lock(out_dir / ".lock")
        try:
            _remove_stale_tmp(out_dir)
            manifest = _manifest(tasks, names, precisions)
            mpath = out_dir / "manifest.json"
            previous = _read_manifest(mpath) if resume else None
            recorded = (previous or {}).pop("checksums", {})
            (previous or {}).pop("complete", None)
            current = previous == manifest
            if previous is not None and not current and not restart_if_changed:
                raise ValueError(f"{out_dir}: --resume with a different sweep configuration")
            if not current:
                # Nothing of another configuration may be taken for this one's data.
                for old in chunk_dir.glob("*.parquet"):
                    old.unlink()
                (out_dir / "results.parquet").unlink(missing_ok=True)
                recorded = {}
            if current:
                for t in tasks:
                    p = chunk_dir / f"{t.key}.parquet"
                    if not p.exists():
                        continue
                    why = _block_problem(p, recorded.get(t.key), t)
                    if why is None:
                        done[t.key] = pq.read_table(p)
                        sums[t.key] = recorded[t.key]
                    elif notice:
                        notice(f"block {t.key}: {why}; measuring it again")
            _write_json(mpath, {**manifest, "checksums": sums, "complete": False})
        except BaseException:
            lock.release()
            raise
    pending = [t for t in tasks if t.key not in done]
    finished = sum(t.count for t in tasks if t.key in done)
    if progress:
        progress(finished, total)

    def record(task: Task, columns: dict[str, npt.NDArray[Any]]) -> None:
        nonlocal finished
        table = to_table(columns)
        if chunk_dir is not None:
            path = chunk_dir / f"{task.key}.parquet"
            _write_atomically(table, path)
            sums[task.key] = _checksum(path)
            _write_json(mpath, {**manifest, "checksums": sums, "complete": False})
        done[task.key] = table
        finished += task.count
        if progress:
            progress(finished, total)

    try:
        _measure_pending(pending, record, executor, workers)
        empty = (LOCALIZED_SCHEMA if localize_errors else SCHEMA).empty_table()
        table = pa.concat_tables([done[t.key] for t in tasks]) if tasks else empty
        if out is not None:
            _write_atomically(table, Path(out) / "results.parquet")
            _write_json(
                Path(out) / "manifest.json", {**manifest, "checksums": sums, "complete": True}
            )
    finally:
        if lock is not None:
            lock.release()
    return table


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
        pool = executor or ProcessPoolExecutor(max_workers=n_workers)
        try:
            futures: dict[Future[dict[str, npt.NDArray[Any]]], Task] = {
                pool.submit(measure_block, t): t for t in pending
            }
            for fut in as_completed(futures):
                record(futures[fut], fut.result())
        finally:
            if own:
                pool.shutdown(wait=True, cancel_futures=True)
