"""The worst-case search and its replayable output."""

from __future__ import annotations

import numpy as np
import pytest

from roundoff import cases, harness
from roundoff.cli import main


def test_twenty_second_search_finds_ten_bits_and_replays_exactly(tmp_path, capsys):
    code = main(
        [
            "fuzz",
            "--method",
            "naive",
            "--precision",
            "float32",
            "--seconds",
            "20",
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
    assert "worst" in capsys.readouterr().out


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
