"""``roundoff track``: the tracking sweep, resumable, and its table."""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Iterator
from concurrent.futures import Executor
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from roundoff.cases.tracks import load_track_families
from roundoff.cli.progress import ProgressBar
from roundoff.cli.reporting import _write_sections
from roundoff.cli.values import UsageError
from roundoff.harness.pool import worker_pool
from roundoff.harness.tracking import plan_tracking, run_tracking
from roundoff.report import tracking as tracking_report

#: The table's columns, as printed.
COLUMNS = (
    ("family", "family"), ("value", "value"), ("precision", "precision"),
    ("arithmetic", "arithmetic"),
    ("coupling", "coupling"), ("form", "form"), ("state_eu_end", "e_u x (end)"),
    ("cov_eu_end", "e_u P (end)"), ("state_eu_max", "e_u x (max)"),
    ("not_pd_steps", "not-PD steps"), ("failed_tracks", "failed tracks"),
    ("nees_in_band", "NEES in band"), ("rmse_over_pcrb", "RMSE/PCRB (end)"),
    ("truth_missing", "truth missing"),
)  # fmt: skip


def markdown(table: pa.Table) -> str:
    """The tracking table as Markdown, one row per filter and block.

    Parameters
    ----------
    table : pyarrow.Table
        From :func:`roundoff.harness.tracking.run_tracking`.

    Returns
    -------
    str
    """
    rows = table.to_pylist()
    head = "| " + " | ".join(t for _, t in COLUMNS) + " |"
    lines = [head, "|" + "---|" * len(COLUMNS)]
    for r in rows:
        cells = [f"{r[k]:.3g}" if isinstance(r[k], float) else str(r[k]) for k, _ in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@contextlib.contextmanager
def _pool(workers: int) -> Iterator[Executor | None]:
    if workers <= 1:
        yield None
        return
    pool = worker_pool(workers)
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _command(args: argparse.Namespace) -> str:
    """The ``roundoff track`` command that measures what ``args`` asked for."""
    parts = ["roundoff track"]
    for flag, values in (("--family", args.family), ("--coupling", args.coupling),
                         ("--form", args.form), ("--precision", args.precision)):  # fmt: skip
        parts += [f"{flag} {v}" for v in values or []]
    for flag, value in (("--tracks", args.tracks), ("--steps", args.steps)):
        if value is not None:
            parts.append(f"{flag} {value}")
    parts.append(f"--truth-tracks {args.truth_tracks} --values {args.values}")
    parts += ["--peers"] if args.peers else []
    return " ".join(parts + [f"--out {args.out}"])


def cmd_track(args: argparse.Namespace) -> int:
    """Run (or resume) the tracking sweep and print its table.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff track``.

    Returns
    -------
    int
        The exit status (0).
    """
    fams = load_track_families()
    if args.family:
        missing = [n for n in args.family if n not in fams]
        if missing:
            raise UsageError(f"--family: unknown families {missing}; known: {sorted(fams)}")
        fams = {n: fams[n] for n in args.family}
    blocks = plan_tracking(
        list(fams.values()),
        args.coupling or ["loose", "loose_debiased", "ekf", "ukf"],
        args.form,
        args.precision or ["float32", "float64", "mixed"],
        args.tracks,
        args.steps,
        args.truth_tracks,
        args.values,
    )
    if not blocks:
        raise UsageError("--form: none of the forms asked for is defined for the couplings asked")
    out = Path(args.out)
    with _pool(args.workers or os.cpu_count() or 1) as pool:
        table = run_tracking(
            blocks, out, peers=args.peers, executor=pool, progress=ProgressBar("track", "blocks")
        )
    pq.write_table(table, out / "tracking.parquet", compression="zstd")
    text = markdown(table)
    (out / "tracking.md").write_text(text, encoding="utf-8")
    print(text, end="")
    if args.report:
        sections = tracking_report.build(table.to_pylist(), fams, _command(args))
        _write_sections(sections, Path(args.report))
        print(f"wrote {Path(args.report) / 'README.md'}")
    return 0
