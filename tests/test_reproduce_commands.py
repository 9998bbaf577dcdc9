"""Every table and figure of the report carries the command that regenerates exactly it
from the stored run (``roundoff report --from RUN --only ID``), and the command does."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

from roundoff import harness, report
from roundoff.cli import main

ROOT = Path(__file__).resolve().parent.parent
REPRODUCE = re.compile(r"^Reproduce: `(roundoff report --from (\S+) --only (\S+))`$", re.M)


def _blocks(md: str) -> dict[str, str]:
    """Each block's Markdown by id: from the blank line before it to its Reproduce line."""
    out = {}
    for m in REPRODUCE.finditer(md):
        head = md.rfind("\n\n", 0, m.start() - 1)
        start = head + 2
        if md[start:].startswith("*"):  # a figure: its caption follows its image
            start = md.rfind("\n\n", 0, head) + 2
        out[m[3]] = md[start : m.end()]
    return out


@pytest.fixture(scope="module")
def quick(quick_reports):
    rep = quick_reports.here
    md = (rep / "README.md").read_text(encoding="utf-8")
    return rep, rep.parent / "run", md


@pytest.mark.xdist_group("quick_report")
def test_every_table_and_figure_names_its_own_command(quick):
    rep, run, md = quick
    found = REPRODUCE.findall(md)
    ids = [i for _, _, i in found]
    assert len(ids) == len(set(ids)), "ids are unique"
    assert {f for _, f, _ in found} == {run.as_posix()}, "every command reads this run"
    tables = len(re.findall(r"^\|(?:---\|)+$", md, re.M))
    figures = md.count("](figures/")
    assert len(ids) == tables + figures and tables >= 60 and figures >= 10
    for i in ids:
        key, what = report.parse_id(i)
        assert key in report.BUILDERS
        if isinstance(what, str):
            assert (rep / "figures" / f"{what}.png").exists()


@pytest.mark.xdist_group("quick_report")
def test_each_sections_commands_print_exactly_its_tables_and_figures(quick, capsys):
    rep, run, md = quick
    expected = _blocks(md)
    by_builder: dict[str, list[str]] = defaultdict(list)
    for i in expected:
        by_builder[report.parse_id(i)[0]].append(i)
    assert set(by_builder) >= {"recommendation", "claims", "summary", "families", "costs"}
    # Beside the report's folder, so that links to docs/ are written the same.
    out = rep.parent / "only" / "rep"
    # The figures the report drew are kept in its run; a block asked for alone is read
    # from there, and asking for some blocks removes none of the others.
    kept = sorted(p.name for p in (run / "drawn").iterdir())
    assert len(kept) >= 2 * md.count("](figures/")
    for key, ids in by_builder.items():
        # One command per section with every id of it: each section is built alone, as
        # for a single id, and every block it made is compared.
        args = ["report", "--from", str(run), "--out", str(out)]
        assert main([*args, *(a for i in ids for a in ("--only", i))]) == 0
        printed = capsys.readouterr().out.replace(
            f"]({(out / 'figures').as_posix()}/", "](figures/"
        )
        got = _blocks("\n\n" + printed)
        assert list(got) == ids, key
        for i in ids:
            assert got[i] == expected[i], i
            what = report.parse_id(i)[1]
            if isinstance(what, str):
                png = f"figures/{what}.png"
                assert (out / png).read_bytes() == (rep / png).read_bytes(), i
    assert sorted(p.name for p in (run / "drawn").iterdir()) == kept
    # What the kept figures stand for: drawn again from the stored run alone (a copy
    # without them), one figure of each section that has some, the same bytes.
    bare = rep.parent / "bare"
    shutil.copytree(run, bare, ignore=shutil.ignore_patterns("drawn"))
    redrawn = rep.parent / "redrawn"
    for ids in by_builder.values():
        figs = [i for i in ids if isinstance(report.parse_id(i)[1], str)]
        if not figs:
            continue
        assert main(["report", "--from", str(bare), "--out", str(redrawn), "--only", figs[0]]) == 0
        png = f"figures/{report.parse_id(figs[0])[1]}.png"
        assert (redrawn / png).read_bytes() == (rep / png).read_bytes(), figs[0]
    capsys.readouterr()


@pytest.mark.xdist_group("quick_report")
def test_a_reproduce_line_run_as_written_prints_its_table(quick):
    rep, _, md = quick
    command, _, block_id = next(m for m in REPRODUCE.findall(md) if m[2] == "summary-1")
    argv = shlex.split(command)
    assert argv[0] == "roundoff"
    done = subprocess.run(
        [sys.executable, "-m", "roundoff.cli", *argv[1:], "--out", str(rep.parent / "lit" / "rep")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == _blocks(md)[block_id]


@pytest.mark.xdist_group("quick_report")
def test_from_measures_nothing_and_says_what_is_missing(quick, tmp_path, capsys):
    run = quick[1]
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    block = sorted((copy / "chunks").glob("*.parquet"))[0]
    block.unlink()
    args = ["report", "--from", str(copy), "--only", "summary-1", "--out", str(tmp_path)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "1 of" in err and "not stored" in err and "nothing was measured" in err
    assert not block.exists(), "the missing block was not measured again"
    assert main(["report", "--from", str(tmp_path / "none"), "--only", "summary-1"]) == 2
    assert "not a finished report run" in capsys.readouterr().err


@pytest.mark.xdist_group("quick_report")
def test_an_unknown_id_names_the_ids_there_are(quick, capsys):
    rep, run, _ = quick
    base = ["report", "--from", str(run), "--out", str(rep.parent / "only" / "rep")]
    assert main([*base, "--only", "summary-99"]) == 2
    assert (
        "summary-99: no such table or figure; summary has ['summary-1']" in capsys.readouterr().err
    )
    assert main([*base, "--only", "nosuch-1"]) == 2
    assert "section one of intro, recommendation" in capsys.readouterr().err


def test_ids_count_tables_per_section_and_name_figures_by_file():
    secs = [
        report.Section("a", ["text", report.Table(["h"], [["1"]])]),
        report.Section("b", [report.Figure("x_y.png", "c", b""), report.Table(["h"], [])], 3),
    ]
    report.number_blocks("families", secs, "roundoff report --from R --only")
    t1, f, t2 = secs[0].blocks[1], secs[1].blocks[0], secs[1].blocks[1]
    assert (t1.id, f.id, t2.id) == ("families-1", "families-x_y", "families-2")
    assert t2.command == "roundoff report --from R --only families-2"
    assert report.parse_id("families-2") == ("families", 2)
    assert report.parse_id("families-x_y") == ("families", "x_y")
    for bad in ("families", "families-", "nosuch-1", ""):
        with pytest.raises(ValueError, match="no table or figure"):
            report.parse_id(bad)


def test_stored_only_refuses_a_folder_without_the_blocks(tmp_path):
    with pytest.raises(ValueError, match="not stored"):
        harness.run(
            ["generic"], ["stable"], ["float64"], instances=1, out=tmp_path / "r", stored_only=True
        )
    with pytest.raises(ValueError, match="needs the folder"):
        harness.run(["generic"], ["stable"], ["float64"], instances=1, stored_only=True)
