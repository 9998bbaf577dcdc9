"""The ``roundoff`` command: the only place that parses arguments, prints or writes files."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import pyarrow as pa

from roundoff import cases, cost, harness, metrics, report, truth
from roundoff.api import trilaterate
from roundoff.methods import get_method, method_names
from roundoff.status import describe

#: Where ``roundoff report`` keeps the sweep it reports on (reused when current).
DEFAULT_RUN_DIR = Path("runs") / "default"

#: The largest --instances a sweep accepts (a typo of 1e12 must not allocate until killed).
MAX_INSTANCES = cases.MAX_INSTANCES


class UsageError(Exception):
    """A mistake in the command line itself: one line on stderr, exit status 2."""


def number(text: str) -> float:
    """A number as users and the report write them: decimal, negative, or a hex float."""
    t = text.strip()
    try:
        return float.fromhex(t) if "0x" in t.lower() else float(t)
    except (ValueError, OverflowError) as exc:
        raise ValueError(f"{text!r} is not a number") from exc


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from exc
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _instances(text: str) -> int:
    value = _positive_int(text)
    if value > MAX_INSTANCES:
        raise argparse.ArgumentTypeError(f"at most {MAX_INSTANCES} cases per sweep point")
    return value


def _positive_float(text: str) -> float:
    try:
        value = number(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc
    if not value > 0 or not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


class ProgressBar:
    """Progress of one phase on stderr (tqdm): ``bar(done, total)`` as the work advances."""

    def __init__(self, label: str, unit: str = "cases", stream: TextIO | None = None) -> None:
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        self.bar: Any = None

    def __call__(self, done: int, total: int) -> None:
        from tqdm import tqdm

        if self.bar is None:
            # Cases already on disk (resume) start the bar, not its rate.
            self.bar = tqdm(
                total=total,
                initial=done,
                desc=self.label,
                unit=f" {self.unit}",
                file=self.stream,
                dynamic_ncols=True,
                mininterval=0.25,
            )
        self.bar.update(done - self.bar.n)
        if done >= total:
            self.bar.close()


def _close_bars() -> None:
    """Close open progress bars, so that an error or interruption is the last line."""
    from tqdm import tqdm

    for bar in list(getattr(tqdm, "_instances", ())):
        bar.close()


def _notice(text: str) -> None:
    sys.stderr.write(f"roundoff: {text}\n")


def _families(args: argparse.Namespace) -> dict[str, cases.Family]:
    fams = cases.load_families(args.cases)
    if args.family:
        missing = [n for n in args.family if n not in fams]
        if missing:
            raise UsageError(f"--family: unknown families {missing}; known: {sorted(fams)}")
        return {n: fams[n] for n in args.family}
    return fams


def cmd_cases(args: argparse.Namespace) -> int:
    fams = cases.load_families(args.cases)
    for name, fam in fams.items():
        n = sum(c for _, _, c in fam.blocks())
        print(f"{name:<15} {n:>6} cases  {fam.description}")
    return 0


def cmd_methods(args: argparse.Namespace) -> int:
    for name in method_names():
        print(f"{name:<10} {get_method(name).summary}")
    return 0


def _methods(args: argparse.Namespace) -> list[str]:
    """--method names restrict the list; user specs (package.module:function) given
    alone are measured beside every built-in evaluation."""
    given = args.method or []
    if given and all(":" in m for m in given):
        return method_names(expensive=False) + given
    return given or method_names(expensive=False)


def _sweep(
    args: argparse.Namespace,
    fams: dict[str, cases.Family],
    out: Path,
    restart_if_changed: bool = False,
) -> pa.Table:
    return harness.run(
        list(fams.values()),
        _methods(args),
        args.precision or list(harness.PRECISIONS),
        instances=args.instances,
        out=out,
        resume=args.resume,
        workers=args.workers,
        progress=ProgressBar("sweep"),
        localize_errors=args.localize,
        restart_if_changed=restart_if_changed,
        notice=_notice,
    )


def cmd_sweep(args: argparse.Namespace) -> int:
    fams = _families(args)
    t0 = time.perf_counter()
    table = _sweep(args, fams, Path(args.out))
    dt = time.perf_counter() - t0
    print(f"{table.num_rows} rows in {dt:.1f} s -> {Path(args.out) / 'results.parquet'}")
    t = report.summary_table(table)
    print(report.to_markdown([report.Section("summary", [t])]).split("\n", 2)[2])
    return 0


def _found_cases(folder: Path) -> list[dict[str, object]]:
    import tomllib

    out: list[dict[str, object]] = []
    for path in sorted(folder.glob("*.toml")):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        method, _, precision = path.stem.rpartition("-")
        rows = data.get("cases") or []
        if not rows:
            continue
        first = rows[0]
        out.append(
            {
                "method": method,
                "precision": precision,
                "bits_lost": first.get("bits_lost"),
                "stations": ", ".join(first["stations"]),
                "ranges": ", ".join(first["ranges"]),
                "file": str(path),
            }
        )
    return out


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
    (out / "README.md").write_text(report.to_markdown(sections), encoding="utf-8")
    (out / "index.html").write_text(report.to_html(sections, meta), encoding="utf-8")


def cmd_report(args: argparse.Namespace) -> int:
    fams = _families(args)
    if args.quick:
        args.instances = args.instances or 20
    default_dir = DEFAULT_RUN_DIR / ("quick" if args.quick else "full")
    run_dir = Path(args.run_dir) if args.run_dir else default_dir
    args.resume = True  # reuse every block already measured with this configuration
    args.localize = True  # the report's "where the bits go" needs the localization
    t0 = time.perf_counter()
    table = _sweep(args, fams, run_dir, restart_if_changed=True)
    slow = [m for m in method_names() if get_method(m).expensive and m not in _methods(args)]
    if slow and args.slow_instances > 0:
        # Iterative peers are slow: measured on a stated subsample, beside the others.
        sub = harness.run(
            list(fams.values()),
            slow,
            args.precision or list(harness.PRECISIONS),
            instances=args.slow_instances if not args.quick else min(args.slow_instances, 3),
            out=run_dir / "slow",
            resume=True,
            workers=args.workers,
            progress=ProgressBar("sweep (" + ", ".join(slow) + ")"),
            localize_errors=True,
            restart_if_changed=True,
        )
        table = pa.concat_tables([table, sub])
    all_methods = _methods(args) + slow
    ops = cost.operation_counts(all_methods)
    n_timing = 1 << (14 if args.quick else 17)
    timings = harness.measure_costs(
        all_methods,
        n=n_timing,
        slow_n=1 << 9,
        progress=ProgressBar(f"timing on {n_timing} cases (information only)", "methods"),
    )
    found = _replayed(_found_cases(Path(args.found)), args)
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
    )
    out = Path(args.out)
    _write_sections(sections, out, meta)
    print(
        f"wrote {out / 'README.md'} and {out / 'index.html'} ({table.num_rows} rows) "
        f"in {time.perf_counter() - t0:.1f} s"
    )
    return 0


def _replayed(found: list[dict[str, object]], args: argparse.Namespace) -> list[dict[str, object]]:
    """Each fuzzing result with its worst case's bits lost under the current code."""
    out = []
    for f in found:
        fam = cases.load_family(str(f["file"]))
        method, precision = str(f["method"]), str(f["precision"])
        try:
            get_method(method)
        except (ValueError, TypeError):
            continue
        t = harness.run([fam], [method], [precision], workers=1)
        bits = t.column("bits_lost").to_numpy()
        out.append({**f, "replayed": float(np.nanmax(bits)) if np.isfinite(bits).any() else 0.0})
    return out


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
            ["git", "status", "--porcelain", "--", "roundoff", "cases"],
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


def _points(args: argparse.Namespace, stations: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    if args.points:
        return _read_points(args.points)
    if args.region:
        lo_hi = np.array(_floats(args.region, 6, "--region")).reshape(3, 2)
        if not (np.isfinite(lo_hi).all() and (lo_hi[:, 1] >= lo_hi[:, 0]).all()):
            raise UsageError(
                "--region: each of x, y, z needs min ≤ max (xmin,xmax,ymin,ymax,zmin,zmax)"
            )
    else:
        # Default: the stations' bounding box grown by its size on every side.
        lo, hi = stations.min(axis=0), stations.max(axis=0)
        size = float((hi - lo).max())
        lo_hi = np.stack([lo - size, hi + size], axis=1)
    rng = np.random.default_rng(args.seed)
    return rng.uniform(lo_hi[:, 0], lo_hi[:, 1], size=(args.samples, 3))


def cmd_recommend(args: argparse.Namespace) -> int:
    from roundoff import recommend

    st = np.array(_floats(args.stations, 9, "--stations")).reshape(3, 3)
    pts = _points(args, st)
    n = pts.shape[0]
    stations = np.broadcast_to(st, (n, 3, 3)).copy()
    ranges = cases.exact_ranges(stations, pts, np.zeros_like(pts), args.dtype)
    batch = cases.CaseBatch(
        "your geometry", "none", np.zeros(n), stations, ranges, pts, np.arange(n), args.seed
    )
    precisions = [args.dtype] + (["mixed"] if args.dtype == "float32" else [])
    methods = _methods(args)
    table = harness.to_table(harness.measure_batch(batch, args.dtype, precisions, methods))
    ops = cost.operation_counts(methods)
    print(f"{n} points; stations {st.tolist()}")
    for a in recommend.advise(table, ops, {"your geometry": "your region"}):
        print(f"\n{a.precision}:")
        print(
            f"{'rank':<5}{'method':<28}{'p99 bits':>9}{'worst':>8}{'p99 rho':>10}"
            f"{'no answer':>11}{'ops/solve':>10}"
        )
        for i, sc in enumerate(a.scores, 1):
            print(
                f"{i:<5}{sc.method:<28}{sc.p99_bits:>9.1f}{sc.max_bits:>8.1f}"
                f"{report.fmt(sc.p99_rho):>10}{100 * sc.no_answer:>10.1f}%"
                f"{report.fmt(sc.ops):>10}"
            )
        print(f"advice: {a.sentence()}")
    return 0


def cmd_errors(args: argparse.Namespace) -> int:
    from roundoff import errors_report

    t0 = time.perf_counter()
    sys.stderr.write("error propagation: closed forms and Monte Carlo...\n")
    sections, headline = errors_report.build(n=args.grid, samples=args.samples)
    out = Path(args.out)
    _write_sections(sections, out)
    for key, (analytic, mc) in headline.items():
        print(f"{key}: analytic {analytic:.6g}, Monte Carlo {mc}")
    print(f"wrote {out / 'README.md'} in {time.perf_counter() - t0:.1f} s")
    return 0


def cmd_fuzz(args: argparse.Namespace) -> int:
    from roundoff import fuzz

    try:
        get_method(args.method)
    except (ValueError, TypeError) as exc:
        raise UsageError(f"--method: {exc}") from exc
    fams = _families(args) if args.family else cases.load_families(args.cases)
    from tqdm import tqdm

    bar = tqdm(
        total=round(args.seconds, 1),
        desc=f"fuzz {args.method}/{args.precision}",
        unit=" s",
        file=sys.stderr,
        dynamic_ncols=True,
        bar_format="{desc} {bar} {n:.1f}/{total:.0f} s {postfix}",
    )

    def show(elapsed: float, evaluations: int, best: float) -> None:
        bar.n = min(round(elapsed, 1), bar.total)
        bar.set_postfix_str(f"{evaluations} cases, best {best:.2f} bits lost", refresh=True)

    found = fuzz.search(
        args.method,
        args.precision,
        seconds=args.seconds,
        families=list(fams.values()),
        seed=args.seed,
        keep=args.keep,
        progress=show,
    )
    bar.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import re

    # A family name is a safe identifier: a user method's "module:function" is not one.
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", f"found-{args.method}-{args.precision}")
    where = f"from {', '.join(fams)}" if args.family else "from every family"
    text = fuzz.to_toml(
        found,
        name,
        f"Worst cases of {args.method} at {args.precision} found by roundoff fuzz "
        f"({args.seconds:g} s, seed {args.seed}, {where})",
    )
    path = out / (re.sub(r"[^A-Za-z0-9_.-]", "_", f"{args.method}-{args.precision}") + ".toml")
    path.write_text(text, encoding="utf-8")
    print(
        f"{found.evaluations} cases in {found.seconds:.1f} s; worst {found.bits[0]:.2f} bits lost"
    )
    print(fuzz.describe_case(found.stations[0], found.ranges[0]))
    print(
        f"wrote {len(found.bits)} cases to {path} (replay: roundoff sweep --cases {out} "
        f"--family {name})"
    )
    return 0


def _floats(text: str, count: int, what: str) -> list[float]:
    parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
    if len(parts) != count:
        raise UsageError(f"{what} needs {count} comma-separated numbers, got {len(parts)}")
    try:
        return [number(p) for p in parts]
    except ValueError as exc:
        raise UsageError(f"{what}: {exc}") from exc


def _read_points(path: str) -> np.ndarray[Any, Any]:
    """x,y,z rows of a CSV file; a first row that is not numbers is a header."""
    import csv

    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(f) if r and any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"--points: cannot read {path}: {exc}") from exc
    out = []
    for i, row in enumerate(rows):
        try:
            vals = [number(c) for c in row]
        except ValueError as exc:
            if i == 0:
                continue  # a header row
            raise UsageError(f"--points: {path} line {i + 1}: {exc}") from exc
        if len(vals) != 3:
            raise UsageError(f"--points: {path} line {i + 1}: needs x,y,z, got {len(vals)} values")
        out.append(vals)
    if not out:
        raise UsageError(f"--points: {path} has no x,y,z rows")
    return np.array(out)


def _print_trace(
    st: np.ndarray[Any, Any],
    rg: np.ndarray[Any, Any],
    name: str,
    dtype: str,
    compute: str,
    ref: truth.ExactSolution,
) -> None:
    from roundoff import trace as tr

    traced = tr.trace(st, rg, method=name, dtype=dtype, compute_dtype=compute)
    exact = tr.exact_intermediates(ref)
    loc = tr.localize(st, rg, method=name, dtype=dtype, compute_dtype=compute, truth=ref)
    lost = loc.bits
    for key, value in traced.items():
        v = np.asarray(value).reshape(-1)
        x = np.asarray(exact.get(key, np.nan)).reshape(-1)
        shown = ", ".join(f"{a:.9g}" for a in v.tolist())
        want = ", ".join(f"{a:.9g}" for a in x.tolist())
        b = float(np.asarray(lost.get(key, np.nan)).reshape(-1)[0])
        fix = ""
        if key in loc.fixed:
            fix = f"  fixing it recovers {float(loc.recovered(key)):5.1f} bits"
        print(f"    {key:<7} {shown:<40} exact {want:<40} bits lost {b:5.1f}{fix}")
    for key in tr.GROUPS:
        if key in loc.fixed:
            label = "D3 D4 B1 B2" if key == "CM" else key
            gain = float(loc.recovered(key))
            print(f"    {label:<7} all exact: fixing them recovers {gain:.1f} bits")


def cmd_solve(args: argparse.Namespace) -> int:
    st = np.array(_floats(args.stations, 9, "--stations")).reshape(3, 3)
    rg = np.array(_floats(args.ranges, 3, "--ranges"))
    dtype = args.dtype
    compute = args.compute_dtype or dtype
    st_r = st.astype(dtype)
    ref = truth.solve(st_r, rg, dtype=dtype)
    kappa = float(metrics.condition_number(st_r, rg.astype(dtype), ref))
    ru, rl = ref.to_float64()
    print(
        f"data {dtype}, compute {compute}; exact status {describe(int(ref.status))}, "
        f"κ = {report.fmt(kappa)}"
    )
    head = f"{'method':<10} {'upper':<44} {'lower':<44} {'status':<18} {'e_u':>9} {'bits':>6}"
    print(head)
    print("-" * len(head))

    def vec(v: np.ndarray[Any, Any]) -> str:
        return "(" + ", ".join(f"{x:.9g}" for x in v.tolist()) + ")"

    print(f"{'exact':<10} {vec(ru):<44} {vec(rl):<44} {describe(int(ref.status)):<18}")
    for name in args.method or method_names():
        sol = trilaterate(st, rg, method=name, dtype=dtype, compute_dtype=compute)
        e_u = float(metrics.error_in_units(sol, ref, st_r))
        print(
            f"{name:<10} {vec(sol.upper):<44} {vec(sol.lower):<44} "
            f"{describe(int(sol.status)):<18} {report.fmt(e_u):>9} "
            f"{report.fmt(float(metrics.bits_lost(e_u, metrics.precision_bits(dtype)))):>6}"
        )
        if args.trace:
            _print_trace(st, rg, name, dtype, compute, ref)
    return 0


def _sweep_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--family", action="append", help="family name (repeatable; default all)")
    p.add_argument("--method", action="append", help="method name (repeatable; default all)")
    p.add_argument(
        "--precision",
        action="append",
        choices=list(harness.PRECISIONS),
        help="precision (repeatable; default all three)",
    )
    p.add_argument(
        "--instances",
        type=_instances,
        default=None,
        help="cases per sweep point (default: the family file's)",
    )
    p.add_argument(
        "--workers", type=_positive_int, default=None, help="processes (default: all cores)"
    )
    p.add_argument("--cases", default=None, help="folder of family files (default: cases/)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="roundoff",
        description="Round-off in closed-form trilateration, measured. "
        "--debug (anywhere) shows tracebacks instead of one-line errors.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("cases", help="list the case families")
    p.add_argument("--cases", default=None, help="folder of family files (default: cases/)")
    p.set_defaults(func=cmd_cases)

    p = sub.add_parser("methods", help="list the registered evaluations")
    p.set_defaults(func=cmd_methods)

    p = sub.add_parser("sweep", help="measure families × methods × precisions into a table")
    _sweep_options(p)
    p.add_argument("--out", default="runs/sweep", help="output folder (default: runs/sweep)")
    p.add_argument("--resume", action="store_true", help="keep blocks already measured in --out")
    p.add_argument(
        "--localize",
        action="store_true",
        help="also record each named intermediate's bits lost and the error with it exact",
    )
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("report", help="sweep (reusing what is current) and write reports/")
    _sweep_options(p)
    p.add_argument(
        "--out",
        default="runs/report",
        help="report folder (default: runs/report; `make report` writes the tracked reports/)",
    )
    p.add_argument("--quick", action="store_true", help="20 cases per sweep point")
    p.add_argument(
        "--run-dir", default=None, help="where the sweep is kept (default: runs/default)"
    )
    p.add_argument("--found", default="cases/found", help="fuzzing results to include")
    p.add_argument(
        "--slow-instances",
        type=lambda t: 0 if t.strip() == "0" else _positive_int(t),
        default=10,
        help="cases per sweep point for slow methods such as lsq (default 10; 0 skips them)",
    )
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("recommend", help="rank every method on your stations and region")
    p.add_argument("--stations", required=True, help="x1,y1,z1,x2,y2,z2,x3,y3,z3")
    p.add_argument("--region", default=None, help="xmin,xmax,ymin,ymax,zmin,zmax (a box)")
    p.add_argument("--points", default=None, help="CSV file of x,y,z points instead of a box")
    p.add_argument("--dtype", choices=["float32", "float64"], default="float64")
    p.add_argument("--samples", type=_positive_int, default=2000, help="points drawn in the box")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--method", action="append", help="method name or package.module:function")
    p.set_defaults(func=cmd_recommend)

    p = sub.add_parser(
        "errors", help="error propagation: the paper's Figs. 4 and 5 with Monte Carlo"
    )
    p.add_argument("--out", default="reports/errors", help="output folder (default reports/errors)")
    p.add_argument(
        "--grid", type=_positive_int, default=81, help="grid points per side (default 81)"
    )
    p.add_argument(
        "--samples", type=_positive_int, default=200_000, help="Monte Carlo samples per point"
    )
    p.set_defaults(func=cmd_errors)

    p = sub.add_parser("fuzz", help="search for the inputs on which a method loses most bits")
    p.add_argument("--method", required=True, help="method name")
    p.add_argument("--precision", choices=list(harness.PRECISIONS), default="float64")
    p.add_argument("--seconds", type=_positive_float, default=60.0, help="time budget (default 60)")
    p.add_argument("--family", action="append", help="start from this family (default all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--keep", type=_positive_int, default=10, help="worst cases to write (default 10)"
    )
    p.add_argument("--out", default="cases/found", help="folder for the replayable family file")
    p.add_argument("--cases", default=None, help="folder of family files (default: cases/)")
    p.set_defaults(func=cmd_fuzz)

    p = sub.add_parser("solve", help="one case: every method's solutions, status and error")
    p.add_argument("--stations", required=True, help="x1,y1,z1,x2,y2,z2,x3,y3,z3")
    p.add_argument("--ranges", required=True, help="r1,r2,r3")
    p.add_argument("--dtype", choices=["float32", "float64"], default="float64")
    p.add_argument("--compute-dtype", choices=["float32", "float64"], default=None)
    p.add_argument("--method", action="append", help="method name (repeatable; default all)")
    p.add_argument(
        "--trace",
        action="store_true",
        help="print each method's named intermediates and their errors",
    )
    p.set_defaults(func=cmd_solve)
    return parser


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit status 2) instead of usage plus error."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


#: Options whose values may start with "-" (a negative number, a negative region).
_VALUED = {"--region", "--stations", "--ranges", "--seconds"}


def _join_values(argv: list[str]) -> list[str]:
    """``--region -10,30,...`` as ``--region=-10,30,...``: argparse would take the
    negative value for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in _VALUED and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


#: Exceptions that are the user's mistakes or the data's, answered in one line.
_ANSWERED = (
    UsageError,
    cases.FamilyError,
    ValueError,
    TypeError,
    OSError,
    KeyError,
)


def main(argv: Sequence[str] | None = None) -> int:
    """The ``roundoff`` command. Every mistake is one line on stderr: exit status 2 for
    the command line, 1 for data and files; ``--debug`` shows the traceback instead."""
    raw = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in raw
    raw = [a for a in raw if a != "--debug"]
    parser = build_parser()
    args = parser.parse_args(_join_values(raw))
    prog = f"roundoff {args.command}"
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        _close_bars()
        hint = ""
        if args.command in ("sweep", "report"):
            hint = "; measured blocks are kept: run the same command again" + (
                " with --resume" if args.command == "sweep" else ""
            )
        sys.stderr.write(f"\n{prog}: interrupted{hint}\n")
        return 130
    except _ANSWERED as exc:
        _close_bars()
        if debug:
            raise
        code = 2 if isinstance(exc, UsageError) else 1
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"{prog}: {text}\n")
        return code


if __name__ == "__main__":
    raise SystemExit(main())
