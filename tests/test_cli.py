"""The command line: report writes measured numbers; solve prints every method."""

from __future__ import annotations

import re

from roundoff import method_names
from roundoff.cli import main


def test_report_quick_writes_a_table_of_measured_errors(tmp_path, capsys):
    assert main(["report", "--quick", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "README.md").read_text()
    for name in method_names():
        assert f"| {name} |" in text
    rows = [line for line in text.splitlines() if line.startswith("| generic | float64 |")]
    assert len(rows) == len(method_names())
    # Every row carries numbers (a median e_u), not placeholders.
    assert all(re.search(r"\| \d", r.split("|", 5)[5]) for r in rows)


def test_solve_prints_truth_and_every_method(capsys):
    code = main(["solve", "--stations", "0,0,0,3,0,0,0,-3,0", "--ranges", "4,5,7"])
    out = capsys.readouterr().out
    assert code == 0
    assert out.startswith("exact")
    assert "[OK]" in out
    for name in method_names():
        assert name in out


def test_unknown_family_is_an_error(tmp_path, capsys):
    assert main(["report", "--family", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown families" in capsys.readouterr().err
