"""The command line: cases, sweep (with kill -9 and --resume), solve, report."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq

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


def test_report_quick_writes_measured_numbers(tmp_path, capsys):
    args = [
        "report",
        "--quick",
        "--out",
        str(tmp_path / "rep"),
        "--run-dir",
        str(tmp_path / "run"),
        "--family",
        "generic",
        "--family",
        "near_plane",
        "--workers",
        "1",
    ]
    assert main(args) == 0
    text = (tmp_path / "rep" / "README.md").read_text()
    for name in method_names():
        assert f"| {name} |" in text
    rows = [
        line
        for line in text.splitlines()
        if line.startswith("| generic | float64 |") and line.count("|") > 12
    ]
    assert len(rows) == len(method_names())  # the summary table: every method, lsq included
    assert all(re.search(r"\| \d", r.split("|", 5)[5]) for r in rows)
    # A second report reuses the measured blocks: same text, but for the timings.
    assert main(args) == 0

    def measured(t):
        # Everything but the Cost section, whose timings vary by run.
        return re.sub(r"\n## Cost.*?(?=\n## |\Z)", "\n", t, flags=re.S)

    assert measured((tmp_path / "rep" / "README.md").read_text()) == measured(text)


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
