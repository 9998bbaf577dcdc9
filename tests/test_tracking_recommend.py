"""``roundoff recommend --motion``: every filter formulation on a user's anchors and
motion model, ranked by the tracking report's rule, and its arguments refused in one
line; the ``user`` trajectory layout it builds on."""

from __future__ import annotations

import numpy as np
import pytest

from roundoff.cases.tracks import user_track_family
from roundoff.cli import main

ROOM4 = "0.5,0.5,2.7,9.5,0.5,0.3,9.5,7.5,2.7,0.5,7.5,0.3"
#: Acquisition: a 10 m prior met by 1 mm ranges at 100 Hz (the family t_acquire's shape).
ACQUIRE = ["--motion", "cv", "--dt", "0.01", "--q", "1e-10", "--sigma", "0.001",
           "--prior", "10,1", "--region", "2,8,2,6,0.5,2"]  # fmt: skip


def _ranked(out: str, precision: str) -> list[list[str]]:
    lines = out.split(f"\n{precision}:\n", 1)[1].splitlines()
    rows = []
    for line in lines[1:]:
        if line.startswith("advice:") or not line.strip():
            break
        rows.append(line.split())
    return rows


def test_recommend_with_a_motion_model_ranks_every_form_and_gates_on_round_off(capsys):
    argv = ["recommend", "--stations", ROOM4, *ACQUIRE, "--dtype", "float32",
            "--tracks", "8", "--steps", "10", "--coupling", "ekf"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("8 tracks of 10 steps (cv, dt 0.01 s")
    for precision in ("float32", "mixed"):
        rows = _ranked(out, precision)
        assert sorted(r[2] for r in rows) == ["conventional", "joseph", "sqrt", "symmetrized", "ud"]
        eligible = [r[3] == "yes" for r in rows]
        assert eligible == sorted(eligible, reverse=True)  # the gate comes first
        advice = out.split(f"\n{precision}:\n", 1)[1].split("advice: ", 1)[1].splitlines()[0]
        assert advice.startswith(f"{precision}: use `ekf` in the `{rows[0][2]}` form")
    # The conventional update in float32 loses P where the factored forms keep it; in
    # float64 arithmetic (mixed) every form keeps it.
    f32 = {r[2]: r[3] for r in _ranked(out, "float32")}
    assert f32["conventional"] == "no" and f32["ud"] == f32["sqrt"] == "yes"
    assert all(r[3] == "yes" for r in _ranked(out, "mixed"))
    assert "anticipating" not in out  # the bias verdict needs both loose couplings


def test_recommend_with_both_loose_couplings_gives_the_bias_verdict_by_its_rule(capsys):
    argv = ["recommend", "--stations", ROOM4, "--motion", "cv", "--sigma", "0.05",
            "--tracks", "6", "--steps", "12", "--coupling", "loose",
            "--coupling", "loose_debiased"]  # fmt: skip
    assert main(argv) == 0
    line = capsys.readouterr().out.split("anticipating the fix's range bias", 1)[1]
    verdict = line.split("): ", 1)[1].split(" (", 1)[0]
    assert verdict in ("matters", "harms", "cannot tell") and "6 tracks" in line
    mean, se = (float(x) for x in line.split("error ", 1)[1].split(" m²")[0].split(" ± "))
    expected = "matters" if mean + 2 * se < 0 else "harms" if mean - 2 * se > 0 else "cannot tell"
    assert verdict == expected


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--sigma", "0"], "--sigma"),
        (["--sigma", "nan"], "--sigma"),
        (["--prior=-1,1"], "--prior"),
        (["--prior", "1"], "--prior"),
        (["--steps", "2001"], "--steps"),
        (["--tracks", "201", "--steps", "1000"], "--tracks × --steps"),
        (["--region", "5,1,0,1,0,1"], "--region"),
        (["--region=-1e308,1e308,0,1,0,1"], "--region"),
        (["--points", "pts.csv"], "--points"),
        (["--method", "kahan"], "--method"),
    ],
)
def test_recommend_with_a_motion_model_refuses_a_bad_argument_in_one_line(capsys, extra, says):
    argv = ["recommend", "--stations", ROOM4, "--motion", "cv", "--sigma", "0.05", *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err


def test_recommend_with_anchors_whose_ranges_overflow_answers_that_every_filter_failed(capsys):
    far = "0,0,3e200,1e200,0,3e200,5e200,8e200,3e200"
    argv = ["recommend", "--stations", far, "--motion", "cv", "--sigma", "0.05",
            "--tracks", "2", "--steps", "3", "--coupling", "ekf"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "float64: no formulation kept every track" in out
    assert all(r[3] == "no" for r in _ranked(out, "float64"))


def test_recommend_with_a_motion_model_takes_three_to_eight_anchors(capsys):
    nine = ",".join(f"{i},{i * i % 7},3" for i in range(9))
    assert main(["recommend", "--stations", nine, "--motion", "cv", "--sigma", "0.05"]) == 2
    assert "3 to 8 anchors" in capsys.readouterr().err


def test_a_user_family_tracks_start_in_its_region_at_its_speed_over_its_anchors():
    st = np.array([[0.0, 0.0, 3.0], [4.0, 0.0, 3.0], [0.0, 4.0, 3.0], [4.0, 4.0, 2.5]])
    region = [1.0, 2.0, 1.0, 3.0, 0.5, 0.5]
    fam = user_track_family(st, region, motion="turn", turn=0.2, speed=2.5, q=0.0, tracks=6,
                            steps=10, seed=3)  # fmt: skip
    b = fam.generate("float32")
    assert (b.stations == st.astype(np.float32).astype(np.float64)).all()
    first = b.states[:, 0]
    assert (first[:, 0] >= 1.0).all() and (first[:, 0] <= 2.0).all()
    assert (first[:, 1] >= 1.0).all() and (first[:, 1] <= 3.0).all() and (first[:, 2] == 0.5).all()
    speed = np.sqrt((b.states[:, :, 3:] ** 2).sum(axis=2))
    assert np.allclose(speed, 2.5, rtol=1e-12)  # q = 0: an exact rotation keeps the speed
    assert b.ranges.dtype == np.float32 and b.ranges.shape == (6, 10, 4)
    again = fam.generate("float32")
    assert np.array_equal(again.ranges, b.ranges) and np.array_equal(again.x0, b.x0)
    for kw, name in (({"sigma": 0.0}, "sigma"), ({"q": -1.0}, "q"), ({"motion": "hop"}, "motion")):
        with pytest.raises(ValueError, match=name):
            user_track_family(st, region, **kw)
    with pytest.raises(ValueError, match="region"):
        user_track_family(st, [2.0, 1.0, 0, 1, 0, 1])
    with pytest.raises(ValueError, match="stations"):
        user_track_family(st[:2], region)
