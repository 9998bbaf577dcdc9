"""The worst-case search and its replayable output."""

from __future__ import annotations

import re

import numpy as np
import pytest

from roundoff import cases, harness
from roundoff.cli import main


def test_twenty_second_search_finds_ten_bits_and_replays_exactly(tmp_path, capsys):
    # --until-bits stops the search once ten bits are found: the property is that a
    # 20-second budget finds them, not that it spends all of it.
    code = main(
        [
            "fuzz",
            "--method",
            "naive",
            "--precision",
            "float32",
            "--seconds",
            "20",
            "--until-bits",
            "10",
            "--family",
            "near_plane",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    fam = cases.load_family(tmp_path / "naive-float32.toml")
    recorded = np.array([c for c in _recorded_bits(tmp_path / "naive-float32.toml")])
    assert recorded[0] >= 10.0
    table = harness.run([fam], ["naive"], ["float32"], workers=1)
    replayed = table.column("bits_lost").to_numpy()
    # Exactness is the point: the hex floats replay bit for bit.
    np.testing.assert_array_equal(replayed, recorded)
    out = capsys.readouterr().out
    assert "worst" in out
    seconds = float(re.search(r"cases in ([0-9.]+) s", out).group(1))
    assert seconds < 20.0
    assert "or until 10 bits" in (tmp_path / "naive-float32.toml").read_text()
    # The search, its replay and the report's fuzzing table say the same of the worst
    # case: its bits, ρ, κ and band.
    k = int(np.argmax(replayed))
    rho, kappa = table.column("rho")[k].as_py(), table.column("kappa")[k].as_py()
    printed = re.search(r"bits lost \(ρ (\S+), κ ([^,;]+)", out)
    assert float(printed[1]) == pytest.approx(rho, rel=5e-3)
    assert float(printed[2]) == pytest.approx(kappa, rel=5e-3)
    (entry,) = harness.fuzz.replay_found(harness.fuzz.read_found(tmp_path))
    assert entry["replayed"] == replayed[k] and entry["rho"] == rho and entry["kappa"] == kappa
    from roundoff.report.context import Context
    from roundoff.report.sections import fuzzing

    row = fuzzing.build(Context({}, {}, found=[entry], figures=False))[0].blocks[1].rows[0]
    assert row[4] == fuzzing.judged_text(entry) and row[4].startswith(f"ρ {rho:.3g}, κ ")


def test_until_bits_stops_at_the_first_round_that_reaches_it_and_never_before():
    from roundoff.harness import fuzz

    fam = [cases.load_families()["near_plane"]]
    # Reached by the starting pool already: no round is run.
    start = fuzz.search("naive", "float32", seconds=30, families=fam, until_bits=1e-9)
    pool = fuzz.search("naive", "float32", seconds=0, families=fam)
    assert start.evaluations == pool.evaluations
    # Out of reach: the whole budget is spent.
    budget = fuzz.search("naive", "float32", seconds=1.0, families=fam, until_bits=1e9)
    assert budget.seconds >= 1.0 and budget.evaluations > pool.evaluations
    # Just above what the pool reached: the search runs rounds, then stops at the first
    # one whose best reaches the target (the one before it stayed below).
    best0 = float(pool.bits[0])
    rounds = []
    found = fuzz.search(
        "naive",
        "float32",
        seconds=30,
        families=fam,
        until_bits=best0 + 1,
        progress=lambda _t, _n, best: rounds.append(best),
    )
    assert found.bits[0] >= best0 + 1 and found.seconds < 30
    assert rounds[-1] >= best0 + 1 and all(b < best0 + 1 for b in rounds[:-1])


def _recorded_bits(path):
    import tomllib

    data = tomllib.loads(path.read_text())
    return [row["bits_lost"] for row in data["cases"]]


def test_replay_family_validation(tmp_path):
    p = tmp_path / "bad.toml"
    base = (
        'name = "x"\ndescription = "d"\ngenerator = "replay"\ninstances = 1\nseed = 0\n'
        '[sweep]\nparameter = "rank"\nvalues = [0.0]\n'
    )
    p.write_text(base)
    with pytest.raises(cases.FamilyError, match="cases"):
        cases.load_family(p)
    p.write_text(base + '[[cases]]\nstations = ["0x1p0"]\nranges = [1, 2, 3]\n')
    with pytest.raises(cases.FamilyError, match="9 station coordinates"):
        cases.load_family(p)
    p.write_text(
        base + '[[cases]]\nstations = ["zz", 0, 0, 1, 0, 0, 0, 1, 0]\nranges = [1, 1, 1]\n'
    )
    with pytest.raises(cases.FamilyError, match="hex float"):
        cases.load_family(p)
    p.write_text(base + "[[cases]]\nstations = [0, 0, 0, 1, 0, 0, 0, 1, 0]\nranges = [1, 1, 1]\n")
    fam = cases.load_family(p)
    b = fam.generate("float64")
    np.testing.assert_array_equal(b.ranges, [[1.0, 1.0, 1.0]])
