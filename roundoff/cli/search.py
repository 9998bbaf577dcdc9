"""``roundoff fuzz``: the worst-input search, its progress bar and its replayable file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from roundoff import cases
from roundoff.cli.sweeps import _families
from roundoff.cli.values import UsageError
from roundoff.harness import fuzz
from roundoff.methods import get_method
from roundoff.report.sections.fuzzing import judged_text


def _fuzz_description(args: argparse.Namespace, families: list[str]) -> str:
    """The found family file's description: what searched, for how long, from where."""
    where = f"from {', '.join(families)}" if args.family else "from every family"
    until = f" or until {args.until_bits:g} bits" if args.until_bits else ""
    return (
        f"Worst cases of {args.method} at {args.precision} found by roundoff fuzz "
        f"({args.seconds:g} s{until}, seed {args.seed}, {where})"
    )


def cmd_fuzz(args: argparse.Namespace) -> int:
    """Search for a method's worst inputs and write them as a replayable family.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff fuzz``.

    Returns
    -------
    int
        The exit status (0).
    """
    try:
        get_method(args.method)
    except (ValueError, TypeError) as exc:
        raise UsageError(f"--method: {exc}") from exc
    # Everything a bad option would break is checked before the search spends its time.
    if args.seed < 0:
        raise UsageError(f"--seed: must be a non-negative integer, got {args.seed}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} is a file; give a folder (the family file goes in it)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out: cannot create {out} ({exc.strerror or exc})") from exc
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
        until_bits=args.until_bits,
    )
    bar.close()
    name, file_name = fuzz.found_names(args.method, args.precision)
    text = fuzz.to_toml(found, name, _fuzz_description(args, list(fams)))
    path = out / file_name
    path.write_text(text, encoding="utf-8")
    worst = fuzz.judged(found.stations[:1], found.ranges[:1], args.method, args.precision)
    print(
        f"{found.evaluations} cases in {found.seconds:.1f} s; worst {found.bits[0]:.2f} bits "
        f"lost ({judged_text({k: v[0] for k, v in worst.items()})}; ρ ≤ 10: the "
        "problem's conditioning, not the method)"
    )
    print(fuzz.describe_case(found.stations[0], found.ranges[0]))
    print(
        f"wrote {len(found.bits)} cases to {path} (replay: roundoff sweep --cases {out} "
        f"--family {name})"
    )
    return 0
