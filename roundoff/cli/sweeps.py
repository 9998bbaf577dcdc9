"""The commands over families: list them, sweep them, report on them, search them."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from roundoff import cases, harness, report
from roundoff.cases.digest import family_digest, multi_family_digest
from roundoff.cases.multistation import load_multi_families
from roundoff.cli.progress import ProgressBar, notice
from roundoff.cli.values import UsageError
from roundoff.core.dtypes import PRECISIONS
from roundoff.methods import get_method, method_names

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
    table = harness.run(
        list(fams.values()),
        methods_to_measure(args),
        args.precision or list(PRECISIONS),
        instances=args.instances,
        out=Path(args.out),
        resume=args.resume,
        workers=args.workers,
        progress=ProgressBar("sweep"),
        localize_errors=args.localize,
        notice=notice,
    )
    dt = time.perf_counter() - t0
    print(f"{table.num_rows} rows in {dt:.1f} s -> {Path(args.out) / 'results.parquet'}")
    t = report.summary_table(table)
    print(report.to_markdown([report.Section("summary", [t])]).split("\n", 2)[2])
    return 0
