"""``roundoff report`` and ``roundoff errors``: the accuracy report (swept, or rebuilt from
a stored run), one of its tables or figures (``--only``), and the error-propagation report."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import sys
import time
from collections.abc import Iterator
from concurrent.futures import Executor
from pathlib import Path

import pyarrow as pa

from roundoff import cases, harness, report
from roundoff.cases.multistation import load_multi_families
from roundoff.cli.progress import ProgressBar, notice
from roundoff.cli.sweeps import DEFAULT_RUN_DIR, _families, methods_to_measure
from roundoff.cli.values import UsageError
from roundoff.core.dtypes import PRECISIONS
from roundoff.harness import fuzz
from roundoff.harness.multi import run_multi
from roundoff.harness.pool import worker_pool
from roundoff.harness.store import write_json
from roundoff.methods import get_method, method_names
from roundoff.methods.registry import preload_kernels
from roundoff.metrics import cost
from roundoff.report import errors as errors_report


def _write_sections(
    sections: list[report.Section], out: Path, meta: dict[str, str] | None = None
) -> None:
    """README.md, index.html and figures/*.png (old figures removed) into ``out``."""
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    for old in figdir.glob("*.png"):
        old.unlink()
    for sec in sections:
        for b in sec.blocks:
            if isinstance(b, report.Figure):
                (figdir / b.name).write_bytes(b.png)
    docs = _docs_root(out)
    (out / "README.md").write_text(report.to_markdown(sections, docs_root=docs), encoding="utf-8")
    (out / "index.html").write_text(report.to_html(sections, meta, docs), encoding="utf-8")


def _docs_root(out: Path) -> str:
    """The path from a report folder to the project's docs/ (its citations' target),
    relative wherever the report is written; "docs" for an installed copy without docs/."""
    docs = Path(__file__).resolve().parents[2] / "docs"
    out = out.resolve()
    try:
        return Path(os.path.relpath(docs, out)).as_posix() if docs.is_dir() else "docs"
    except ValueError:  # another drive
        return docs.as_posix()


#: ``report --quick``: cases per sweep point, per sweep point of the slow methods (lsq),
#: and per multi-station block (each family at its fewest stations only). A smoke
#: test of every section, not a measurement to quote.
QUICK_INSTANCES = 20
QUICK_SLOW = 1
QUICK_MULTI = 2


#: What a report run keeps beside its sweeps: the options that define it (so that
#: ``--from`` rebuilds the same report) and the timings it measured (machine-dependent,
#: so read back rather than measured again).
RUN_OPTIONS = "report.json"
RUN_TIMINGS = "timings.json"
_STORED = (
    "family",
    "method",
    "precision",
    "instances",
    "cases",
    "quick",
    "slow_instances",
    "multi_instances",
    "found",
)


def _check_only(ids: list[str] | None) -> None:
    """Every ``--only`` id parsed before any work (UsageError naming the option)."""
    for block_id in ids or []:
        try:
            report.parse_id(block_id)
        except ValueError as exc:
            raise UsageError(f"--only: {exc}") from exc


def cmd_report(args: argparse.Namespace) -> int:
    """Sweep (reusing every current block), time the methods and write the report; with
    ``--from``, rebuild it from a stored run (nothing measured); with ``--only``, print
    the named tables and figures instead of writing the report.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff report``.

    Returns
    -------
    int
        The exit status (0).
    """
    _check_only(args.only)
    stored = args.from_dir is not None
    if stored:
        args = _restored(args)
    run_dir = Path(args.from_dir or args.run_dir or DEFAULT_RUN_DIR / _kind(args))
    t0 = time.perf_counter()
    fams = _families(args)
    with _report_pool(args, stored) as pool:
        table, all_methods = _three_station(args, fams, run_dir, stored, pool)
        n_timing = 1 << (12 if args.quick else 17)
        if stored:
            timings = json.loads((run_dir / RUN_TIMINGS).read_text(encoding="utf-8"))
        else:
            # Alone in this process (the pool idles). The slow methods (lsq, ~4 ms a solve)
            # on 16 cases when quick: 64 took 1.06 of its 1.45 s of timing.
            timings = harness.measure_costs(
                all_methods,
                n=n_timing,
                slow_n=1 << (4 if args.quick else 9),
                progress=ProgressBar(f"timing on {n_timing} cases (information only)", "methods"),
            )
        only = args.only
        # Rebuilding blocks from a stored run reads (or replays) only what their sections use.
        needs = {report.parse_id(i)[0] for i in only} if stored and only else set(report.BUILDERS)
        multi = _multi_sweep(args, run_dir, stored, pool) if "multistation" in needs else None
        if not stored:
            write_json(run_dir / RUN_TIMINGS, timings)
            write_json(run_dir / RUN_OPTIONS, {k: getattr(args, k) for k in _STORED})
        found = fuzz.replay_found(fuzz.read_found(Path(args.found))) if "fuzzing" in needs else []
        meta = _report_meta(fams, table, n_timing)
        sections = report.build(
            table,
            fams,
            "roundoff report" + (" --quick" if args.quick else ""),
            ops=cost.operation_counts(all_methods),
            timings=timings,
            found=found,
            meta=meta,
            progress=ProgressBar("building the report", "sections"),
            multi=multi,
            figures=not args.no_figures
            and (only is None or any(isinstance(report.parse_id(i)[1], str) for i in only)),
            reproduce=f"roundoff report --from {run_dir.as_posix()} --only",
            only=only,
            pool=pool,
            # The quick report is a smoke test: the lower bound's sample (9 CPU-s) is not.
            bounds=not args.quick,
            store=run_dir / "drawn",
        )
    out = Path(args.out)
    if only is not None:
        _print_blocks(sections, only, out)
        return 0
    _write_sections(sections, out, meta)
    print(
        f"wrote {out / 'README.md'} and {out / 'index.html'} ({table.num_rows} rows) "
        f"in {time.perf_counter() - t0:.1f} s"
    )
    return 0


@contextlib.contextmanager
def _report_pool(args: argparse.Namespace, stored: bool) -> Iterator[Executor | None]:
    """The worker processes every part of a measured report runs on — the sweeps, the
    multi-station sweep and the figures — started and warmed once (None: rebuilt from a
    stored run, or one worker). One pool instead of one per part: each new pool's workers
    load the kernels again, and the report waited on them between its parts."""
    workers = args.workers or os.cpu_count() or 1
    if stored or workers <= 1:
        yield None
        return
    pool = worker_pool(workers)
    try:
        slow = [m for m in method_names() if get_method(m).expensive]
        names = [*methods_to_measure(args), *slow]
        harness.warm_pool(pool, names, workers)
        # The timing runs in this process: its kernels load while the workers sweep
        # (3.3 s that the report otherwise waited between its sweeps and its timing).
        preload_kernels([m for m in names if m in method_names()])
        yield pool
    finally:
        # Interrupted (Ctrl-C, an error): the blocks queued are dropped, not measured
        # first; every finished block is already on disk.
        pool.shutdown(wait=True, cancel_futures=True)


def _kind(args: argparse.Namespace) -> str:
    return "quick" if args.quick else "full"


def _restored(args: argparse.Namespace) -> argparse.Namespace:
    """``args`` with the options of the run stored in ``--from`` (they define its report)."""
    folder = Path(args.from_dir)
    try:
        saved = json.loads((folder / RUN_OPTIONS).read_text(encoding="utf-8"))
        (folder / RUN_TIMINGS).stat()
    except (OSError, ValueError) as exc:
        raise UsageError(
            f"--from {folder}: not a finished report run ({exc}); make one with "
            f"`roundoff report --run-dir {folder}`"
        ) from exc
    return argparse.Namespace(**{**vars(args), **{k: saved.get(k) for k in _STORED}})


def _three_station(
    args: argparse.Namespace,
    fams: dict[str, cases.Family],
    run_dir: Path,
    stored: bool,
    pool: Executor | None = None,
) -> tuple[pa.Table, list[str]]:
    """The three-station sweep (every current block reused; only read with ``stored``),
    with the slow methods' subsample beside it, and the methods measured."""
    try:
        # The report's "where the bits go" needs the localization; the report keeps its
        # blocks (to reuse them), not their concatenation.
        table = harness.run(
            list(fams.values()),
            methods_to_measure(args),
            args.precision or list(PRECISIONS),
            instances=args.instances or (QUICK_INSTANCES if args.quick else None),
            out=run_dir,
            resume=True,
            workers=args.workers,
            executor=pool,
            progress=ProgressBar("sweep"),
            localize_errors=True,
            restart_if_changed=True,
            notice=notice,
            results=False,
            stored_only=stored,
        )
        measured = methods_to_measure(args)
        slow = [m for m in method_names() if get_method(m).expensive and m not in measured]
        if slow and args.slow_instances > 0:
            more = _slow_sweep(args, fams, run_dir, slow, stored, pool)
            table = pa.concat_tables([table, more])
    except ValueError as exc:
        if not stored:
            raise
        raise UsageError(f"--from: {exc}") from exc
    return table, measured + slow


def _print_blocks(sections: list[report.Section], only: list[str], out: Path) -> None:
    """Each named block as the report shows it; a figure's file written to out/figures/."""
    found = {b.id: b for s in sections for b in s.blocks if not isinstance(b, str)}
    docs = _docs_root(out)
    for block_id in only:
        b = found.get(block_id)
        if b is None:
            key = report.parse_id(block_id)[0]
            known = [i for i in found if i and i.startswith(key + "-")]
            raise UsageError(f"--only {block_id}: no such table or figure; {key} has {known}")
        if isinstance(b, report.Figure):
            (out / "figures").mkdir(parents=True, exist_ok=True)
            (out / "figures" / b.name).write_bytes(b.png)
            print(report.block_markdown(b, (out / "figures").as_posix(), docs))
        else:
            print(report.block_markdown(b, docs_root=docs))
        print()


def _slow_sweep(
    args: argparse.Namespace,
    fams: dict[str, cases.Family],
    run_dir: Path,
    slow: list[str],
    stored: bool,
    pool: Executor | None = None,
) -> pa.Table:
    """Iterative peers (lsq) are slow: measured on a stated subsample, beside the others."""
    return harness.run(
        list(fams.values()),
        slow,
        args.precision or list(PRECISIONS),
        instances=min(args.slow_instances, QUICK_SLOW) if args.quick else args.slow_instances,
        out=run_dir / "slow",
        resume=True,
        workers=args.workers,
        executor=pool,
        progress=ProgressBar("sweep (" + ", ".join(slow) + ")"),
        localize_errors=True,
        restart_if_changed=True,
        results=False,
        stored_only=stored,
    )


def _multi_sweep(
    args: argparse.Namespace, run_dir: Path, stored: bool, pool: Executor | None = None
) -> pa.Table | None:
    """The multi-station sweep of the report (None with ``--multi-instances 0``; only
    read with ``stored``)."""
    if args.multi_instances == 0:
        return None
    fams = list(load_multi_families().values())
    if args.quick:
        # Each family's fewest stations only (the same cases as in a full run: a case's
        # seed names its station count). Its most stations too took 5.4 of the quick
        # report's 20 s: the iterative solvers' per-iteration overhead on tiny blocks.
        fams = [dataclasses.replace(f, stations=(min(f.stations),)) for f in fams]
    return run_multi(
        fams,
        run_dir / "multi",
        instances=args.multi_instances or (QUICK_MULTI if args.quick else None),
        progress=ProgressBar("multi-station sweep", "blocks"),
        workers=args.workers,
        stored_only=stored,
        executor=pool,
    )


def _report_meta(fams: dict[str, cases.Family], table: pa.Table, n_timing: int) -> dict[str, str]:
    """The page header: version, commit, seeds, counts (no timestamps: reproducible)."""
    import subprocess
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("roundoff")
    except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        ver = "unknown"
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "roundoff", "found"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        commit = head + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        commit = "not a git checkout"
    fam_names = list(dict.fromkeys(table.column("family").to_pylist()))
    seeds = ", ".join(f"{n} {fams[n].seed}" for n in fam_names if n in fams)
    return {
        "roundoff version": ver,
        "commit": commit,
        "rows": str(table.num_rows),
        "families": str(len(fam_names)),
        "seeds": seeds,
        "timing batch": f"batches of {n_timing} generic cases",
    }


def cmd_errors(args: argparse.Namespace) -> int:
    """Write the error-propagation report (the paper's Figs. 4 and 5 with Monte Carlo).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff errors``.

    Returns
    -------
    int
        The exit status (0).
    """
    t0 = time.perf_counter()
    sys.stderr.write("error propagation: closed forms and Monte Carlo...\n")
    sections, headline = errors_report.build(n=args.grid, samples=args.samples)
    out = Path(args.out)
    _write_sections(sections, out)
    for key, (analytic, mc) in headline.items():
        print(f"{key}: analytic {analytic:.6g}, Monte Carlo {mc}")
    print(f"wrote {out / 'README.md'} in {time.perf_counter() - t0:.1f} s")
    return 0
