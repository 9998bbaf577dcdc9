"""Every bad family file or option is answered in one line naming the file and key,
before any work starts."""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any

import pytest

from roundoff.cases import FamilyError
from roundoff.cases.files import parse_family
from roundoff.cases.multistation import MAX_SWEEP_VALUES, load_multi_families, parse_multi_family
from roundoff.cli import main

REPLAY: dict[str, Any] = {
    "name": "r",
    "description": "d",
    "generator": "replay",
    "sweep": {"parameter": "case", "values": [0]},
    "instances": 1,
    "seed": 1,
    "cases": [{"stations": [0, 0, 0, 4, 0, 0, 0, 4, 0], "ranges": [3, 3, 3]}],
}


def _multi(**changes: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "m_x",
        "description": "d",
        "generator": "far",
        "stations": [4, 6],
        "noise": 0.001,
        "instances": 2,
        "seed": 3,
        "sweep": {"parameter": "offset", "values": [1e3, 1e5]},
    }
    data.update(changes)
    return data


def test_a_valid_replay_and_multi_family_parse() -> None:
    assert parse_family(REPLAY, "r.toml").name == "r"
    assert parse_multi_family(_multi(), "m.toml").values == (1e3, 1e5)


@pytest.mark.parametrize(
    ("changes", "says"),
    [
        ({"cases": [1, 2]}, "r.toml: cases[0] must be a table"),
        ({"seed": "abc"}, "r.toml: 'seed' must be a non-negative integer"),
        ({"seed": -1}, "r.toml: 'seed' must be a non-negative integer"),
    ],
)
def test_bad_replay_families_name_the_file_and_key(changes: dict[str, Any], says: str) -> None:
    with pytest.raises(FamilyError, match=re.escape(says)):
        parse_family({**REPLAY, **changes}, "r.toml")


@pytest.mark.parametrize(
    ("changes", "says"),
    [
        ({"parameters": {"rooom": 5.0}}, "m.toml: parameters.rooom: generator 'far' has no"),
        ({"noise": -0.1}, "m.toml: noise must be in"),
        ({"noise": 2.0}, "m.toml: noise must be in"),
        ({"sweep": {"parameter": "offset", "values": [1e308]}}, "m.toml: sweep.values[0] = "),
        (
            {"sweep": {"parameter": "offset", "values": [1.0] * (MAX_SWEEP_VALUES + 1)}},
            f"m.toml: sweep.values has {MAX_SWEEP_VALUES + 1} values; at most",
        ),
    ],
)
def test_bad_multi_families_name_the_file_and_key(changes: dict[str, Any], says: str) -> None:
    with pytest.raises(FamilyError) as err:
        parse_multi_family(_multi(**changes), "m.toml")
    assert str(err.value).startswith(says), str(err.value)


def test_the_sweep_value_limit_is_just_inside() -> None:
    values = [1e3] * MAX_SWEEP_VALUES
    fam = parse_multi_family(_multi(sweep={"parameter": "offset", "values": values}), "m.toml")
    assert len(fam.values) == MAX_SWEEP_VALUES


def test_duplicate_multi_family_names_are_refused(tmp_path: Path) -> None:
    text = (Path(__file__).parents[1] / "cases" / "multi" / "far_offset.toml").read_text()
    (tmp_path / "a.toml").write_text(text)
    (tmp_path / "b.toml").write_text(text)
    with pytest.raises(
        FamilyError, match=r"b.toml: name 'm_far_offset' is already the name of a.toml"
    ):
        load_multi_families(tmp_path)
    (tmp_path / "b.toml").write_text("name = [")
    with pytest.raises(FamilyError, match=r"b.toml: not valid TOML"):
        load_multi_families(tmp_path)


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        (["--seed", "-1"], "--seed: must be a non-negative integer"),
        (["--out", "FILE"], "is a file"),
    ],
)
def test_bad_fuzz_options_are_refused_before_the_search(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], says: str
) -> None:
    (tmp_path / "FILE").write_text("")
    extra = [str(tmp_path / "FILE") if e == "FILE" else e for e in extra]
    t0 = time.perf_counter()
    code = main(["fuzz", "--method", "naive", "--seconds", "60", *extra])
    assert code == 2
    assert time.perf_counter() - t0 < 30  # refused, not searched for 60 s
    assert says in capsys.readouterr().err


def test_solve_trace_of_an_invalid_input_shows_no_placeholder_intermediates(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code = main(
        ["solve", "--stations", "0,0,0,4,0,0,0,4,0", "--ranges=-1,4.1,4.1", "--method", "naive"]
        + ["--trace"]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "trace: none — the input is flagged INVALID_INPUT" in out
    assert "D3" not in out and "bits lost" not in out
