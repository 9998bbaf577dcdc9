"""The commands over families: list them, sweep them, report on them, search them."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import pyarrow as pa

from roundoff import cases, harness, report
from roundoff.cases.digest import family_digest, multi_family_digest
from roundoff.cases.multistation import load_multi_families
from roundoff.cli.progress import ProgressBar, notice
from roundoff.cli.values import UsageError
from roundoff.core.dtypes import PRECISIONS
from roundoff.harness import fuzz
from roundoff.harness.multi import run_multi
from roundoff.methods import get_method, method_names
from roundoff.metrics import cost
from roundoff.report import errors as errors_report

#: Where ``roundoff report`` keeps the sweep it reports on (reused when current).
DEFAULT_RUN_DIR = Path("runs") / "default"


def _families(args: argparse.Namespace) -> dict[str, cases.Family]:
    fams = cases.load_families(args.cases)
    if args.family:
        missing = [n for n in args.family if n not in fams]
        if missing:
            raise UsageError(f"--family: unknown families {missing}; known: {sorted(fams)}")
        return {n: fams[n] for n in args.family}
    return fams


def cmd_cases(args: argparse.Namespace) -> int:
    """List the case families, one line each.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff cases``.

    Returns
    -------
    int
        The exit status (0).
    """
    fams = cases.load_families(args.cases)
    if args.hash:
        # Three-station families per data dtype, then (default folder only) the
        # multi-station ones: the digests a reader compares with another machine's.
        for name, fam in fams.items():
            for dt in fam.dtypes:
                print(f"{name:<24} {dt:<8} {family_digest(fam, dt, args.instances)}")
        if args.cases is None:
            for name, mf in load_multi_families().items():
                for dt in ("float32", "float64"):
                    digest = multi_family_digest(mf, dt, args.instances)
                    print(f"multi/{name:<18} {dt:<8} {digest}")
        return 0
    for name, fam in fams.items():
        n = sum(c for _, _, c in fam.blocks())
        print(f"{name:<15} {n:>6} cases  {fam.description}")
    return 0


def cmd_methods(args: argparse.Namespace) -> int:
    """List the registered evaluations, one line each.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff methods``.

    Returns
    -------
    int
        The exit status (0).
    """
    for name in method_names():
        print(f"{name:<10} {get_method(name).summary}")
    return 0


def methods_to_measure(args: argparse.Namespace) -> list[str]:
    """The methods a command measures.

    ``--method`` names restrict the list; user specs (``package.module:function``)
    given alone are measured beside every built-in evaluation.

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    list of str
    """
    given = args.method or []
    if given and all(":" in m for m in given):
        return method_names(expensive=False) + given
    return given or method_names(expensive=False)


def _sweep(
    args: argparse.Namespace,
    fams: dict[str, cases.Family],
    out: Path,
    *,
    instances: int | None,
    resume: bool,
    localize: bool,
    restart: bool = False,
    results: bool = True,
) -> pa.Table:
    return harness.run(
        list(fams.values()),
        methods_to_measure(args),
        args.precision or list(PRECISIONS),
        instances=instances,
        out=out,
        resume=resume,
        workers=args.workers,
        progress=ProgressBar("sweep"),
        localize_errors=localize,
        restart_if_changed=restart,
        notice=notice,
        results=results,
    )


def cmd_sweep(args: argparse.Namespace) -> int:
    """Measure families × methods × precisions into a results table.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff sweep``.

    Returns
    -------
    int
        The exit status (0).
    """
    fams = _families(args)
    t0 = time.perf_counter()
    table = _sweep(
        args,
        fams,
        Path(args.out),
        instances=args.instances,
        resume=args.resume,
        localize=args.localize,
    )
    dt = time.perf_counter() - t0
    print(f"{table.num_rows} rows in {dt:.1f} s -> {Path(args.out) / 'results.parquet'}")
    t = report.summary_table(table)
    print(report.to_markdown([report.Section("summary", [t])]).split("\n", 2)[2])
    return 0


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
#: and per multi-station block (each family at its fewest and most stations only). A smoke
#: test of every section, not a measurement to quote.
QUICK_INSTANCES = 20
QUICK_SLOW = 1
QUICK_MULTI = 2


def cmd_report(args: argparse.Namespace) -> int:
    """Sweep (reusing every current block), time the methods and write the report.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff report``.

    Returns
    -------
    int
        The exit status (0).
    """
    fams = _families(args)
    instances = args.instances or (QUICK_INSTANCES if args.quick else None)
    default_dir = DEFAULT_RUN_DIR / ("quick" if args.quick else "full")
    run_dir = Path(args.run_dir) if args.run_dir else default_dir
    precisions = args.precision or list(PRECISIONS)
    t0 = time.perf_counter()
    # Every block already measured with this configuration is reused; the report's
    # "where the bits go" needs the localization.
    # The report keeps its blocks (to reuse them), not their concatenation.
    table = _sweep(
        args,
        fams,
        run_dir,
        instances=instances,
        resume=True,
        localize=True,
        restart=True,
        results=False,
    )
    slow = [
        m for m in method_names() if get_method(m).expensive and m not in methods_to_measure(args)
    ]
    if slow and args.slow_instances > 0:
        table = pa.concat_tables([table, _slow_sweep(args, fams, run_dir, slow, precisions)])
    all_methods = methods_to_measure(args) + slow
    ops = cost.operation_counts(all_methods)
    n_timing = 1 << (12 if args.quick else 17)
    timings = harness.measure_costs(
        all_methods,
        n=n_timing,
        slow_n=1 << (6 if args.quick else 9),
        progress=ProgressBar(f"timing on {n_timing} cases (information only)", "methods"),
    )
    multi = _multi_sweep(args, run_dir)
    found = fuzz.replay_found(fuzz.read_found(Path(args.found)))
    command = "roundoff report" + (" --quick" if args.quick else "")
    meta = _report_meta(fams, table, n_timing)
    sections = report.build(
        table,
        fams,
        command,
        ops=ops,
        timings=timings,
        found=found,
        meta=meta,
        progress=ProgressBar("building the report", "sections"),
        multi=multi,
        figures=not args.no_figures,
    )
    out = Path(args.out)
    _write_sections(sections, out, meta)
    print(
        f"wrote {out / 'README.md'} and {out / 'index.html'} ({table.num_rows} rows) "
        f"in {time.perf_counter() - t0:.1f} s"
    )
    return 0


def _slow_sweep(
    args: argparse.Namespace,
    fams: dict[str, cases.Family],
    run_dir: Path,
    slow: list[str],
    precisions: list[str],
) -> pa.Table:
    """Iterative peers (lsq) are slow: measured on a stated subsample, beside the others."""
    return harness.run(
        list(fams.values()),
        slow,
        precisions,
        instances=min(args.slow_instances, QUICK_SLOW) if args.quick else args.slow_instances,
        out=run_dir / "slow",
        resume=True,
        workers=args.workers,
        progress=ProgressBar("sweep (" + ", ".join(slow) + ")"),
        localize_errors=True,
        restart_if_changed=True,
        results=False,
    )


def _multi_sweep(args: argparse.Namespace, run_dir: Path) -> pa.Table | None:
    """The multi-station sweep of the report (None with ``--multi-instances 0``)."""
    if args.multi_instances == 0:
        return None
    fams = list(load_multi_families().values())
    if args.quick:
        # Each family's fewest and most stations only (the same cases as in a full run:
        # a case's seed names its station count).
        fams = [
            dataclasses.replace(f, stations=tuple(sorted({min(f.stations), max(f.stations)})))
            for f in fams
        ]
    return run_multi(
        fams,
        run_dir / "multi",
        instances=args.multi_instances or (QUICK_MULTI if args.quick else None),
        progress=ProgressBar("multi-station sweep", "blocks"),
        workers=args.workers,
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
