"""``roundoff track``: the tracking sweep, resumable, and its table; ``roundoff recommend
--motion``: every formulation ranked on a user's anchors and motion model."""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
from collections.abc import Iterator
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from roundoff.cases.tracks import MAX_TRACKS, load_track_families, user_track_family
from roundoff.cli.progress import ProgressBar
from roundoff.cli.reporting import _write_sections
from roundoff.cli.values import UsageError, floats, region_box
from roundoff.harness.pool import worker_pool
from roundoff.harness.tracking import plan_tracking, run_tracking
from roundoff.report import tracking as tracking_report
from roundoff.tracking.verdicts import Z_BIAS, advice_sentence, bias_verdict, rank_formulations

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
        cells = [_cell(r[k]) for k, _ in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _cell(v: Any) -> str:
    """A table cell: floats to 3 digits, NaN (not judged: a user's filter has no exact
    recursion) as a dash."""
    if isinstance(v, float):
        return "—" if np.isnan(v) else f"{v:.3g}"
    return str(v)


def _user_filters(specs: list[str] | None) -> list[str]:
    """Each ``--filter`` imported here first (a UsageError naming it, before any work)."""
    from roundoff.tracking.user import get_filter

    for spec in specs or []:
        if ":" not in spec:
            raise UsageError(f"--filter: expected package.module:function, got {spec!r}")
        try:
            get_filter(spec)
        except (ValueError, TypeError) as exc:
            raise UsageError(f"--filter: {exc}") from exc
    return list(specs or [])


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
                         ("--form", args.form), ("--precision", args.precision),
                         ("--filter", args.filter)):  # fmt: skip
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
        [*(args.coupling or list(COUPLINGS)), *_user_filters(args.filter)],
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


#: ``recommend --motion``'s bounds: steps a track (its exact replay takes ≈ 3 ms a
#: step) and track-steps a block (the states and covariances kept, 336 bytes each).
MAX_RECOMMEND_STEPS = 2_000
MAX_RECOMMEND_TRACK_STEPS = 200_000
#: Track-steps of all blocks together under which ``recommend --motion`` measures in
#: its own process (≈ 3 s of work on this machine).
SMALL_TRACK_STEPS = 20_000
#: Every coupling ``recommend --motion`` ranks.
COUPLINGS = ("loose", "loose_debiased", "ekf", "ukf")


def _start_region(args: argparse.Namespace, st: np.ndarray[Any, Any]) -> list[float]:
    """``--region``, or the anchors' bounding box with its z range grown by a quarter of
    its largest side each way (tags below and above a flat set of anchors)."""
    return [float(v) for v in region_box(args.region, st, (0.0, 0.0, 0.25)).ravel()]


def _check_tracking(args: argparse.Namespace, n: int) -> tuple[float, float]:
    """``recommend --motion``'s own arguments checked before any work, each in one line;
    returns the prior."""
    if args.points:
        raise UsageError("--points: not with --motion (the tracks start in --region)")
    if args.method:
        raise UsageError("--method: not with --motion (the filters are ranked: --coupling)")
    if not 3 <= n <= 8:
        raise UsageError(f"--stations: tracking takes 3 to 8 anchors, got {n}")
    if not (np.isfinite(args.sigma) and args.sigma > 0):
        raise UsageError(f"--sigma: tracking needs the range noise, a number > 0; got {args.sigma}")
    prior = floats(args.prior, 2, "--prior")
    if not all(np.isfinite(v) and v > 0 for v in prior):
        raise UsageError(f"--prior: both standard deviations must be numbers > 0, got {prior}")
    if args.steps > MAX_RECOMMEND_STEPS:
        raise UsageError(f"--steps: at most {MAX_RECOMMEND_STEPS} with recommend, got {args.steps}")
    if args.tracks > MAX_TRACKS:
        raise UsageError(f"--tracks: at most {MAX_TRACKS}, got {args.tracks}")
    if args.tracks * args.steps > MAX_RECOMMEND_TRACK_STEPS:
        raise UsageError(
            f"--tracks × --steps: at most {MAX_RECOMMEND_TRACK_STEPS} track-steps, got "
            f"{args.tracks * args.steps}"
        )
    return prior[0], prior[1]


def cmd_recommend_tracking(args: argparse.Namespace, flat: np.ndarray[Any, Any]) -> int:
    """``recommend --motion``: every filter formulation on tracks over the user's anchors
    with the user's motion model, ranked by the tracking report's rule
    (:func:`roundoff.tracking.verdicts.rank_formulations`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff recommend``.
    flat : ndarray, shape (3n,)
        The anchors' coordinates, checked finite.

    Returns
    -------
    int
        The exit status (0).
    """
    st = flat.reshape(-1, 3)
    prior = _check_tracking(args, st.shape[0])
    try:
        fam = user_track_family(
            st, _start_region(args, st), motion=args.motion, steps=args.steps, dt=args.dt,
            q=args.q, sigma=args.sigma, turn=args.turn if args.motion == "turn" else 0.0,
            speed=args.speed, prior=prior, tracks=args.tracks, seed=args.seed,
        )  # fmt: skip
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    precisions = [args.dtype] + (["mixed"] if args.dtype == "float32" else [])
    couplings = args.coupling or COUPLINGS
    mine = _user_filters(args.filter)
    blocks = plan_tracking(
        [fam], [*couplings, *mine], None, precisions, args.tracks, args.steps, 1, "first"
    )
    # A pool's start (its processes import and load the kernels, ≈ 3 s) pays only when
    # the blocks are longer than that together.
    small = len(blocks) * args.tracks * args.steps < SMALL_TRACK_STEPS
    with tempfile.TemporaryDirectory() as tmp, _pool(1 if small else os.cpu_count() or 1) as pool:
        table = run_tracking(
            blocks, Path(tmp), executor=pool, progress=ProgressBar("recommend", "blocks")
        )
    print(
        f"{args.tracks} tracks of {args.steps} steps ({args.motion}, dt {args.dt:g} s, "
        f"q {args.q:g} m²/s³), {st.shape[0]} anchors, range noise sigma = {args.sigma:g} m"
    )
    _print_rankings(table.to_pylist(), precisions)
    _print_user_filters(table.to_pylist())
    if {"loose", "loose_debiased"} <= set(couplings):
        v = bias_verdict(fam.generate("float64", 0, count=args.tracks, steps=args.steps))
        print(
            f"\nanticipating the fix's range bias (loose vs loose_debiased, UD, float64, "
            f"{v['tracks']} tracks, {v['left_out']} left out): {v['verdict']} (mean paired "
            f"difference of the late mean squared error {v['mean_difference']:.3g} ± "
            f"{v['standard_error']:.2g} m², decided at {Z_BIAS:g} standard errors)"
        )
    return 0


def _print_user_filters(rows: list[dict[str, Any]]) -> None:
    """The user's filters' rows (form "own"): judged statistically, beside the ranking."""
    mine = [r for r in rows if r["form"] == "own"]
    if not mine:
        return
    print("\nyour filters (no exact recursion known: judged against the true motion only):")
    print(f"{'filter':<32}{'precision':<10}{'failed':>7}{'not-PD':>8}{'RMSE/PCRB':>11}"
          f"{'NEES in band':>14}")  # fmt: skip
    for r in mine:
        print(
            f"{r['coupling']:<32}{r['precision']:<10}{r['failed_tracks']:>7}"
            f"{r['not_pd_steps']:>8}{r['rmse_over_pcrb']:>11.3g}{r['nees_in_band']:>14.2f}"
        )


def _print_rankings(rows: list[dict[str, Any]], precisions: list[str]) -> None:
    """Each precision's formulations in the rule's order, and the advice."""
    for precision in precisions:
        ranked = rank_formulations(rows, precision)
        print(f"\n{precision}:")
        print(
            f"{'rank':<5}{'coupling':<16}{'form':<14}{'eligible':>9}{'RMSE/PCRB':>11}"
            f"{'worst e_u':>11}{'NEES in band':>14}{'steps/s':>10}"
        )
        for i, e in enumerate(ranked, 1):
            print(
                f"{i:<5}{e['coupling']:<16}{e['form']:<14}{'yes' if e['eligible'] else 'no':>9}"
                f"{e['rmse_over_pcrb']:>11.3g}{e['worst_eu']:>11.3g}{e['nees_in_band']:>14.2f}"
                f"{e['steps_per_second']:>10.3g}"
            )
        print(f"advice: {advice_sentence(ranked, precision).replace('**', '')}")
