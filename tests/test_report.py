"""The report and the recommendation: sections, images, rules, user methods."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from roundoff import harness, method_names, recommend, report
from roundoff.cli import main

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def small_table():
    return harness.run(
        ["near_plane", "paper_fig4a", "generic"],
        None,
        list(harness.PRECISIONS),
        instances=9,
        workers=1,
    )


def test_report_has_every_section_and_valid_images(small_table):
    costs = {m: {"float32": 10.0, "float64": 20.0} for m in method_names(expensive=False)}
    found = [
        {
            "method": "naive",
            "precision": "float32",
            "bits_lost": 14.2,
            "stations": "0x1p0",
            "ranges": "0x1p0",
            "file": "cases/found/naive-float32.toml",
        }
    ]
    sections = report.build(small_table, {}, "test", costs=costs, found=found)
    titles = [s.title for s in sections]
    for needed in (
        "Recommendation",
        "The paper's claims, measured",
        "Cost",
        "Summary by family",
        "Family `near_plane`",
        "Family `paper_fig4a`",
        "Worst cases found by fuzzing",
    ):
        assert needed in titles
    figs = [b for s in sections for b in s.blocks if isinstance(b, report.Figure)]
    names = {f.name for f in figs}
    assert {"near_plane.png", "paper_fig4a_heatmap.png"} <= names
    assert all(f.png.startswith(PNG) and len(f.png) > 5000 for f in figs)
    md = report.to_markdown(sections)
    page = report.to_html(sections)
    assert "](figures/near_plane.png)" in md
    assert page.count("data:image/png;base64,") == len(figs)
    assert "Measured verdict" in md and "Measured verdict" in page


def _synthetic(bits: dict[str, float], rho: dict[str, float], n: int = 200) -> pa.Table:
    rng = np.random.default_rng(0)
    cols = {f.name: [] for f in harness.SCHEMA}
    for m, b in bits.items():
        x = b + 0.05 * rng.normal(size=n)
        cols["family"] += ["generic"] * n
        cols["parameter"] += ["none"] * n
        cols["value"] += [0.0] * n
        cols["case_id"] += list(range(n))
        cols["seed"] += [0] * n
        cols["method"] += [m] * n
        cols["precision"] += ["float64"] * n
        cols["dtype"] += ["float64"] * n
        cols["compute_dtype"] += ["float64"] * n
        cols["e_u"] += list(2.0**x)
        cols["bits_lost"] += list(x)
        cols["bits_of_error"] += list(x)
        cols["kappa"] += [1.0] * n
        cols["rho"] += [rho[m]] * n
        cols["status"] += [0] * n
        cols["truth_status"] += [0] * n
    return harness.to_table({k: np.array(v) for k, v in cols.items()})


def test_recommendation_follows_the_table():
    t = _synthetic({"a": 9.0, "b": 3.0, "c": 6.0}, {"a": 1, "b": 1, "c": 1})
    adv = recommend.advise(t)
    assert adv[0].best == "b" and not adv[0].tie
    assert [s.method for s in adv[0].ranking] == ["b", "c", "a"]
    assert adv[0].margin_bits == pytest.approx(3.0, abs=0.3)


def test_recommendation_says_when_two_tie_within_noise():
    t = _synthetic({"a": 5.0, "b": 5.1, "c": 9.0}, {"a": 40.0, "b": 1.0, "c": 1.0})
    adv = recommend.advise(t)[0]
    assert adv.tie
    assert adv.best == "b"  # tied on bits; ρ breaks the tie
    assert "tied with a" in adv.sentence()


def test_lost_answers_count_as_total_loss():
    t = _synthetic({"a": 2.0, "b": 3.0}, {"a": 1, "b": 1})
    cols = {n: t.column(n).to_numpy(zero_copy_only=False).copy() for n in t.column_names}
    a = cols["method"] == "a"
    cols["bits_lost"][np.flatnonzero(a)[:10]] = np.nan  # 5% of a's cases without an answer
    adv = recommend.advise(harness.to_table(cols))[0]
    assert adv.best == "b"
    assert adv.ranking[1].no_answer == pytest.approx(0.05)


def test_user_method_appears_in_sweep_report_and_recommendation(tmp_path, capsys):
    spec = "examples.my_solver:solve"
    t = harness.run(
        ["generic"], [*method_names(expensive=False), spec], ["float64"], instances=20, workers=1
    )
    assert spec in set(t.column("method").to_numpy(zero_copy_only=False))
    args = [
        "report",
        "--quick",
        "--family",
        "generic",
        "--family",
        "near_plane",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "rep"),
        "--run-dir",
        str(tmp_path / "run"),
        "--method",
        spec,
    ]
    assert main(args) == 0
    md = (tmp_path / "rep" / "README.md").read_text()
    assert spec in md
    assert (tmp_path / "rep" / "index.html").exists()
    assert any(p.read_bytes().startswith(PNG) for p in (tmp_path / "rep" / "figures").glob("*.png"))
    capsys.readouterr()
    assert (
        main(
            [
                "recommend",
                "--stations",
                "0,0,0,4,0,0,0,4,0",
                "--region",
                "0,4,0,4,1,3",
                "--samples",
                "200",
                "--method",
                spec,
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert spec in out and "advice: use" in out


def test_default_method_is_the_committed_reports_general_recommendation():
    from pathlib import Path

    import roundoff

    text = (Path(__file__).resolve().parent.parent / "reports" / "README.md").read_text()
    row = next(
        line
        for line in text.splitlines()
        if line.startswith("| float64 | overall (worst regime) |")
    )
    recommended = row.split("|")[3].strip().strip("*")
    assert roundoff.DEFAULT_METHOD == recommended
