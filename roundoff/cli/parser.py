"""The command line's grammar: every verb and option, with one-line errors."""

from __future__ import annotations

import argparse
from typing import Any

from roundoff.cli import reporting, search, single, sweeps, tracking
from roundoff.cli.values import instances, nonneg_float, positive_float, positive_int
from roundoff.core.dtypes import PRECISIONS


class _Help(argparse.RawDescriptionHelpFormatter):
    """Help that shows every option's default (unless its text already says it) and
    keeps the examples' line breaks."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is False
            or default == argparse.SUPPRESS
            or action.option_strings == []
            or isinstance(action, argparse._HelpAction)
        ):
            return text
        shown = ", ".join(map(str, default)) if isinstance(default, list) else default
        return f"{text} (default: {shown})" if text else f"default: {shown}"


#: One line of what each verb does, and the examples its --help ends with.
_VERBS: dict[str, tuple[str, list[str]]] = {
    "cases": (
        "List the case families: name, cases, description (default: the folder cases/).",
        ["roundoff cases", "roundoff cases --hash", "roundoff cases --cases my_families/"],
    ),
    "methods": ("List the registered evaluations and what each computes.", ["roundoff methods"]),
    "sweep": (
        "Measure every case x method x precision against the exact truth, as Parquet.",
        [
            "roundoff sweep --family near_plane --method kahan --precision float32",
            "roundoff sweep --out runs/big --resume",
        ],
    ),
    "report": (
        "Sweep (reusing blocks measured by the same code) and write README.md, index.html, "
        "figures/.",
        [
            "roundoff report --quick",
            "roundoff report --quick --method examples.my_solver:solve",
            "roundoff report --out reports",
            "roundoff report --from runs/default/full --only summary-1",
        ],
    ),
    "recommend": (
        "Rank every method on your stations and region (with --motion: every tracking filter), "
        "with advice.",
        [
            "roundoff recommend --stations 0,0,0,4,0,0,0,4,0 --region -5,5,-5,5,1,3",
            "roundoff recommend --stations 0,0,0,10,0,0,0,10,0,10,10,0.5 --sigma 0.01",
            "roundoff recommend --stations 1,1,3,9,2,3,5,7,3,1,7,3 --motion cv --sigma 0.05 "
            "--region 2,8,2,6,0.5,2",
        ],
    ),
    "errors": (
        "Error propagation (the paper's Section IV): Figs. 4 and 5 from closed forms, each "
        "checked by Monte Carlo.",
        ["roundoff errors --out runs/errors --grid 21 --samples 20000"],
    ),
    "fuzz": (
        "Search for the inputs on which a method loses most bits; writes a replayable family file.",
        [
            "roundoff fuzz --method stable --precision float32 --seconds 10",
            "roundoff fuzz --method naive --precision float32 --seconds 20 --until-bits 10",
        ],
    ),
    "track": (
        "Kalman filters over range tracks, judged against their exact recursion and the "
        "PCRB; resumable.",
        [
            "roundoff track --family t_acquire --precision float32 --values first",
            "roundoff track --coupling ekf --form ud --form conventional --tracks 20 --peers",
            "roundoff track --values first --peers --report reports/tracking",
            "roundoff track --family t_line --filter examples.my_filter:ekf --values first",
        ],
    ),
    "solve": (
        "One case: every method's two solutions, status and error against the exact truth.",
        [
            "roundoff solve --stations 0,0,0,4,0,0,0,4,0 --ranges 3,3,3",
            "roundoff solve --stations 0,0,0,4,0,0,0,4,0 --ranges 3,3,3 --dtype float32 --trace",
        ],
    ),
}


def _verb(sub: Any, name: str, summary: str) -> argparse.ArgumentParser:
    """A subcommand with its one-line summary, description, examples and --debug."""
    description, examples = _VERBS[name]
    p: argparse.ArgumentParser = sub.add_parser(
        name,
        help=summary,
        description=description,
        epilog="examples:\n" + "\n".join(f"  {e}" for e in examples),
        formatter_class=_Help,
    )
    _debug_option(p)
    return p


def _debug_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--debug",
        action="store_true",
        help="show the traceback of an error instead of one line (anywhere on the line)",
    )


def _sweep_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--family", action="append", help="family name (repeatable; default all)")
    p.add_argument("--method", action="append", help="method name (repeatable; default all)")
    p.add_argument(
        "--precision",
        action="append",
        choices=list(PRECISIONS),
        help="precision (repeatable; default all three)",
    )
    p.add_argument(
        "--instances",
        type=instances,
        default=None,
        help="cases per sweep point (default: the family file's)",
    )
    p.add_argument(
        "--workers", type=positive_int, default=None, help="processes (default: all cores)"
    )
    p.add_argument("--cases", default=None, help="folder of family files (default: cases/)")


def build_parser() -> argparse.ArgumentParser:
    """The grammar of the ``roundoff`` command.

    It is long because it is the command's whole grammar in one place: one short
    block per verb, read top to bottom like ``roundoff --help``.

    Returns
    -------
    argparse.ArgumentParser
        With one-line errors (exit status 2).
    """
    parser = _Parser(
        prog="roundoff",
        description="Round-off in closed-form trilateration, measured against an exact truth.",
        epilog="examples:\n  roundoff report --quick\n  roundoff solve --stations "
        "0,0,0,4,0,0,0,4,0 --ranges 3,3,3\n  roundoff VERB --help",
        formatter_class=_Help,
    )
    _debug_option(parser)
    sub = parser.add_subparsers(dest="command", required=True, metavar="VERB")

    p = _verb(sub, "cases", "list the case families")
    p.add_argument("--cases", default=None, help="folder of family files (default: cases/)")
    p.add_argument(
        "--hash",
        action="store_true",
        help="print each family's SHA-256 case digest per data dtype (compare across machines)",
    )
    p.add_argument(
        "--instances",
        type=instances,
        default=None,
        help="with --hash: cases per sweep point (default: the family file's)",
    )
    p.set_defaults(func=sweeps.cmd_cases)

    p = _verb(sub, "methods", "list the registered evaluations")
    p.set_defaults(func=sweeps.cmd_methods)

    p = _verb(sub, "sweep", "measure families × methods × precisions into a table")
    _sweep_options(p)
    p.add_argument("--out", default="runs/sweep", help="output folder (default: runs/sweep)")
    p.add_argument("--resume", action="store_true", help="keep blocks already measured in --out")
    p.add_argument(
        "--localize",
        action="store_true",
        help="also record each named intermediate's bits lost and the error with it exact",
    )
    p.set_defaults(func=sweeps.cmd_sweep)

    p = _verb(sub, "report", "sweep (reusing what is current) and write a report (runs/report)")
    _sweep_options(p)
    p.add_argument(
        "--out",
        default="runs/report",
        help="report folder (default: runs/report; `make report` writes the tracked reports/)",
    )
    p.add_argument(
        "--quick", action="store_true", help="a small sweep (a few cases per sweep point)"
    )
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="tables and text only: no figures/ (most of the building time; default: draw them)",
    )
    p.add_argument(
        "--run-dir",
        default=None,
        help="where the sweep is kept (default: runs/default/full, or runs/default/quick "
        "with --quick)",
    )
    p.add_argument("--found", default="found", help="folder of fuzzing results to replay")
    p.add_argument(
        "--from",
        dest="from_dir",
        default=None,
        metavar="RUN_DIR",
        help="rebuild from the run a report stored there (its options, sweeps and timings; "
        "nothing measured; default: sweep)",
    )
    p.add_argument(
        "--only",
        action="append",
        default=None,
        metavar="ID",
        help="print this table or figure only (its id is in its Reproduce line; a figure "
        "is also written to OUT/figures/; repeatable; default: the whole report)",
    )
    p.add_argument(
        "--slow-instances",
        type=lambda t: 0 if t.strip() == "0" else positive_int(t),
        default=10,
        help="cases per sweep point for slow methods such as lsq (default 10; 0 skips them)",
    )
    p.add_argument(
        "--multi-instances",
        type=lambda t: 0 if t.strip() == "0" else positive_int(t),
        default=None,
        help="cases per block of the multi-station families (default each file's; 0 skips)",
    )
    p.set_defaults(func=reporting.cmd_report)

    p = _verb(sub, "recommend", "rank every method (or tracking filter) on your geometry")
    p.add_argument(
        "--stations",
        required=True,
        help="x1,y1,z1,x2,y2,z2,x3,y3,z3[,...]: three stations (closed forms), or more "
        "(least-squares solvers)",
    )
    p.add_argument(
        "--sigma",
        type=float,
        default=0.0,
        help="range noise standard deviation for more than three stations (length unit)",
    )
    p.add_argument(
        "--anchor-sigma",
        default=None,
        metavar="S1,S2,...",
        help="each station's range noise instead of --sigma (more than three stations; "
        "the solvers then weigh them by 1/sigma^2; default: --sigma for all)",
    )
    p.add_argument(
        "--region",
        default=None,
        help="xmin,xmax,ymin,ymax,zmin,zmax: a box of points (default: the stations' "
        "bounding box grown by its largest side on every side)",
    )
    p.add_argument("--points", default=None, help="CSV file of x,y,z points instead of a box")
    p.add_argument("--dtype", choices=["float32", "float64"], default="float64", help="data dtype")
    p.add_argument("--samples", type=positive_int, default=2000, help="points drawn in the box")
    p.add_argument("--seed", type=int, default=0, help="seed of the drawn points")
    p.add_argument(
        "--method",
        action="append",
        help="method name or package.module:function (repeatable; default all)",
    )
    t = p.add_argument_group(
        "tracking (with --motion: every filter formulation on tracks over your anchors, "
        "3 to 8 of them; --sigma is then the range noise, --region the box the tracks "
        "start in, --dtype the filters' data)"
    )
    t.add_argument("--motion", choices=["cv", "turn"], default=None,
                   help="the motion model: constant velocity, or turning at --turn rad/s "
                   "(default: no tracking)")  # fmt: skip
    t.add_argument("--dt", type=positive_float, default=0.1, help="step (s; default 0.1)")
    t.add_argument("--q", type=nonneg_float, default=0.01,
                   help="process noise intensity (m²/s³; default 0.01)")  # fmt: skip
    t.add_argument("--turn", type=nonneg_float, default=0.1,
                   help="turn rate with --motion turn (rad/s; default 0.1)")  # fmt: skip
    t.add_argument("--speed", type=positive_float, default=1.0,
                   help="the tracks' speed (m/s; default 1)")  # fmt: skip
    t.add_argument("--prior", default="0.5,0.2",
                   help="the filters' prior standard deviations: position (m), velocity "
                   "(m/s) (default 0.5,0.2)")  # fmt: skip
    t.add_argument("--coupling", action="append", choices=tracking.COUPLINGS,
                   help="rank only these couplings (repeatable; default all four)")  # fmt: skip
    t.add_argument("--tracks", type=positive_int, default=20, help="tracks (default 20)")
    t.add_argument("--steps", type=positive_int, default=200, help="steps a track (default 200)")
    t.add_argument("--filter", action="append", metavar="MODULE:FUNCTION",
                   help="your own filter on the same tracks, judged statistically beside the "
                   "ranking (repeatable; default none)")  # fmt: skip
    p.set_defaults(func=single.cmd_recommend)

    p = _verb(sub, "errors", "error propagation: the paper's Figs. 4 and 5 with Monte Carlo")
    p.add_argument("--out", default="reports/errors", help="output folder (default reports/errors)")
    p.add_argument(
        "--grid", type=positive_int, default=81, help="grid points per side (default 81)"
    )
    p.add_argument(
        "--samples",
        type=positive_int,
        default=200_000,
        help="Monte Carlo samples per point (default 200000)",
    )
    p.set_defaults(func=reporting.cmd_errors)

    p = _verb(sub, "fuzz", "search for the inputs on which a method loses most bits")
    p.add_argument("--method", required=True, help="method name")
    p.add_argument(
        "--precision", choices=list(PRECISIONS), default="float64", help="precision scheme"
    )
    p.add_argument("--seconds", type=positive_float, default=60.0, help="time budget (default 60)")
    p.add_argument(
        "--until-bits",
        type=positive_float,
        default=None,
        help="stop early once a case loses at least this many bits (default: use the budget)",
    )
    p.add_argument("--family", action="append", help="start from this family (default all)")
    p.add_argument("--seed", type=int, default=0, help="seed of the search")
    p.add_argument(
        "--keep", type=positive_int, default=10, help="worst cases to write (default 10)"
    )
    p.add_argument("--out", default="found", help="folder for the replayable family file")
    p.add_argument("--cases", default=None, help="folder of family files (default: cases/)")
    p.set_defaults(func=search.cmd_fuzz)

    p = _verb(sub, "track", "Kalman filters over range tracks against their exact recursion")
    p.add_argument("--family", action="append", help="trajectory family (repeatable; default all)")
    p.add_argument(
        "--coupling",
        action="append",
        choices=["loose", "loose_debiased", "ekf", "ukf"],
        help="coupling (repeatable; default all four)",
    )
    p.add_argument(
        "--form",
        action="append",
        choices=["conventional", "symmetrized", "joseph", "sqrt", "ud"],
        help="covariance form (repeatable; default every form of each coupling)",
    )
    p.add_argument(
        "--precision",
        action="append",
        choices=["float32", "float64", "mixed"],
        help="precision (repeatable; default all three)",
    )
    p.add_argument(
        "--tracks", type=positive_int, default=None, help="tracks (default: the family's)"
    )
    p.add_argument("--steps", type=positive_int, default=None, help="steps (default: the family's)")
    p.add_argument(
        "--truth-tracks",
        type=positive_int,
        default=2,
        help="tracks judged against the exact recursion",
    )
    p.add_argument(
        "--values", choices=["all", "first"], default="all", help="sweep values of each family"
    )
    p.add_argument(
        "--peers", action="store_true", help="FilterPy's filters beside (the peers extra)"
    )
    p.add_argument(
        "--filter",
        action="append",
        metavar="MODULE:FUNCTION",
        help="your own filter beside ours, judged statistically (repeatable; default none; "
        "signature: roundoff.tracking.user)",
    )
    p.add_argument("--out", default="runs/track", help="run folder (blocks are kept and reused)")
    p.add_argument(
        "--report",
        default=None,
        help="also write the tracking report (README.md, index.html, figures/) here",
    )
    p.add_argument(
        "--workers", type=positive_int, default=None, help="processes (default: all cores)"
    )
    p.set_defaults(func=tracking.cmd_track)

    p = _verb(sub, "solve", "one case: every method's solutions, status and error")
    p.add_argument("--stations", required=True, help="x1,y1,z1,x2,y2,z2,x3,y3,z3")
    p.add_argument("--ranges", required=True, help="r1,r2,r3")
    p.add_argument("--dtype", choices=["float32", "float64"], default="float64", help="data dtype")
    p.add_argument(
        "--compute-dtype",
        choices=["float32", "float64"],
        default=None,
        help="dtype of every intermediate (default: --dtype)",
    )
    p.add_argument("--method", action="append", help="method name (repeatable; default all)")
    p.add_argument(
        "--trace",
        action="store_true",
        help="print each method's named intermediates and their errors",
    )
    p.set_defaults(func=single.cmd_solve)
    return parser


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit status 2) instead of usage plus error."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


#: Options whose values may start with "-" (a negative number, a negative region).
_VALUED = {"--region", "--stations", "--ranges", "--seconds"}


def join_values(argv: list[str]) -> list[str]:
    """Options whose values may start with "-", joined to their values.

    ``--region -10,30,...`` becomes ``--region=-10,30,...``: argparse would take
    the negative value for an option.

    Parameters
    ----------
    argv : list of str

    Returns
    -------
    list of str
    """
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
