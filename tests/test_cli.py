"""The command line: cases, sweep (with kill -9 and --resume), solve, report."""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

from roundoff import harness, method_names
from roundoff.cli import main
from tests.test_harness import same_table


def test_cases_lists_every_family_with_a_description(capsys):
    assert main(["cases"]) == 0
    out = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in out]
    from roundoff.cases import load_families

    assert "near_plane" in names and "paper_fig4a" in names
    assert sorted(names) == sorted(load_families())
    assert all(len(line.split()) > 3 for line in out)


@pytest.mark.xdist_group("quick_report")
def test_report_quick_writes_measured_numbers(quick_reports):
    text = (quick_reports.here / "README.md").read_text()
    for name in method_names():
        assert f"| {name} |" in text
    rows = [
        line
        for line in text.splitlines()
        if line.startswith("| generic | float64 |") and line.count("|") > 12
    ]
    # The summary table: every method, lsq and the user's solver included, each measured.
    assert len(rows) == len(method_names()) + 1
    assert all(re.search(r"\| \d", r.split("|", 5)[5]) for r in rows)
    # A second report reuses the measured blocks: same text, but for the timings.
    from tests.conftest import quick_report_args

    base = quick_reports.here.parent
    args = quick_report_args(base)
    args[args.index("--out") + 1] = str(base / "again")
    # In a copy of the run: a report rewrites its run's timings, and the other tests
    # rebuild the first report's tables from that run.
    shutil.copytree(base / "run", base / "run-again")
    args[args.index("--run-dir") + 1] = str(base / "run-again")
    # Without figures (drawing is most of a build; they are checked on the first report).
    assert main([*args, "--no-figures"]) == 0
    assert not list((base / "again" / "figures").glob("*.png"))

    def measured(t):
        # Everything but the Cost section, whose timings vary by run, and the figures.
        t = re.sub(r"\n## Cost.*?(?=\n## |\Z)", "\n", t, flags=re.S)
        t = re.sub(r"--from \S+ --only", "--only", t)  # each names its own run folder
        figure = r"!\[[^\n]*\]\(figures/[^)\n]+\)\n\n\*[^\n]*\*\n\n(Reproduce: `[^`\n]*`\n\n?)?"
        return re.sub(figure, "", t).rstrip("\n")

    again = (base / "again" / "README.md").read_text()
    assert "](figures/" in text and "](figures/" not in again
    assert measured(again) == measured(text)


_VERBS = ["cases", "methods", "sweep", "report", "recommend", "errors", "fuzz", "solve", "track"]


@pytest.mark.parametrize("verb", _VERBS)
def test_every_help_has_a_description_an_example_the_defaults_and_debug(verb, capsys):
    from roundoff.cli.parser import build_parser

    with pytest.raises(SystemExit) as exc:
        main([verb, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--debug" in out
    assert f"examples:\n  roundoff {verb}" in out
    description = out.split("\n\n")[1]
    assert description and "\n" not in description.strip() and description.strip().endswith(".")
    # Every option that has a default says it.
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for action in sub.choices[verb]._actions:
        if action.default not in (None, False) and action.option_strings and action.help:
            if action.default == argparse.SUPPRESS:
                continue
            flag = action.option_strings[-1]
            options = out.split("\noptions:\n", 1)[1]
            block = options.split(f"\n  {flag}", 1)[1].split("\n  -", 1)[0]
            assert "default" in block, (verb, flag)


def test_main_help_lists_every_verb_and_debug(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "--debug" in out and "examples:" in out
    for verb in _VERBS:
        assert f"\n    {verb}" in out


def test_solve_prints_a_table_with_errors_against_the_truth(capsys):
    code = main(
        ["solve", "--stations", "0,0,0,3,0,0,0,-3,0", "--ranges", "4,5,6", "--dtype", "float32"]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "exact" in out and "κ" in out
    for name in method_names(expensive=False):
        line = next(ln for ln in out.splitlines() if ln.startswith(name))
        assert re.search(r"OK\s+[\d.e+-]+\s+[\d.e+-]+$", line), line


def test_unknown_family_is_a_one_line_usage_error(tmp_path, capsys):
    assert main(["report", "--family", "nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown families ['nope']" in err[0]


def test_sweep_killed_with_sigkill_resumes_to_the_same_table(tmp_path):
    out = tmp_path / "sweep"
    args = [
        "--family",
        "near_plane",
        "--method",
        "naive",
        "--method",
        "kahan",
        "--precision",
        "float64",
        "--instances",
        "600",
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "roundoff.cli", "sweep", "--out", str(out), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    chunks = out / "chunks"
    deadline = time.time() + 60
    while time.time() < deadline and len(list(chunks.glob("*.parquet"))) < 3:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = len(list(chunks.glob("*.parquet")))
    total = len(harness.plan(["near_plane"], ["naive", "kahan"], ["float64"], 600))
    assert 3 <= kept < total
    assert main(["sweep", "--out", str(out), "--resume", *args]) == 0
    resumed = pq.read_table(out / "results.parquet")
    fresh = harness.run(["near_plane"], ["naive", "kahan"], ["float64"], instances=600, workers=1)
    assert same_table(resumed, fresh)
