"""The ``roundoff`` command: the only place that parses arguments, prints or writes files."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from roundoff import cases, harness, report, truth
from roundoff.api import trilaterate
from roundoff.methods import get_method, method_names
from roundoff.status import describe

DEFAULT_REPORT_FAMILIES = ("generic", "near_plane")


def _progress(done: int, total: int, label: str) -> None:
    width = 30
    filled = int(width * done / max(total, 1))
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {label:<30}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def cmd_report(args: argparse.Namespace) -> int:
    fams = cases.load_families(args.cases)
    names = args.family or list(DEFAULT_REPORT_FAMILIES)
    missing = [n for n in names if n not in fams]
    if missing:
        print(
            f"roundoff report: unknown families {missing}; known: {sorted(fams)}", file=sys.stderr
        )
        return 2
    instances = 20 if args.quick else None
    by_family: dict[str, list[harness.Measurement]] = {}
    t0 = time.perf_counter()
    for i, name in enumerate(names):
        _progress(i, len(names), name)
        by_family[name] = harness.measure_family(fams[name], instances=instances)
    _progress(len(names), len(names), "done")
    command = "roundoff report" + (" --quick" if args.quick else "")
    text = report.render_markdown(by_family, {n: fams[n].description for n in names}, command)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "README.md").write_text(text, encoding="utf-8")
    print(f"wrote {out / 'README.md'} in {time.perf_counter() - t0:.1f} s")
    return 0


def cmd_methods(args: argparse.Namespace) -> int:
    for name in method_names():
        print(f"{name:<10} {get_method(name).summary}")
    return 0


def _floats(text: str, count: int, what: str) -> list[float]:
    parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
    if len(parts) != count:
        raise SystemExit(f"roundoff solve: {what} needs {count} comma-separated numbers")
    return [float(p) for p in parts]


def cmd_solve(args: argparse.Namespace) -> int:
    st = np.array(_floats(args.stations, 9, "--stations")).reshape(3, 3)
    rg = np.array(_floats(args.ranges, 3, "--ranges"))
    dtype, compute = harness.PRECISIONS[args.precision]
    ref = truth.solve(st, rg, dtype=dtype)
    ru, rl = ref.to_float64()
    print(f"exact      upper {ru.tolist()}  lower {rl.tolist()}  [{describe(int(ref.status))}]")
    for name in args.method or method_names():
        sol = trilaterate(st, rg, method=name, dtype=dtype, compute_dtype=compute)
        print(
            f"{name:<10} upper {sol.upper.tolist()}  lower {sol.lower.tolist()}  "
            f"[{describe(int(sol.status))}]"
        )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="roundoff", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("report", help="measure the default families and write reports/README.md")
    p.add_argument("--out", default="reports", help="output folder (default: reports)")
    p.add_argument("--quick", action="store_true", help="20 cases per sweep point")
    p.add_argument("--family", action="append", help="family name (repeatable)")
    p.add_argument("--cases", default=None, help="folder of family files (default: cases/)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("methods", help="list the registered evaluations")
    p.set_defaults(func=cmd_methods)

    p = sub.add_parser("solve", help="solve one case with every method and the exact truth")
    p.add_argument("--stations", required=True, help="x1,y1,z1,x2,y2,z2,x3,y3,z3")
    p.add_argument("--ranges", required=True, help="r1,r2,r3")
    p.add_argument("--precision", choices=list(harness.PRECISIONS), default="float64")
    p.add_argument("--method", action="append", help="method name (repeatable; default all)")
    p.set_defaults(func=cmd_solve)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
