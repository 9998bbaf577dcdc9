"""A user's own filter beside ours (roundoff.tracking.user): registered or named as
``package.module:function``, run on the rounded inputs, flagged where it fails or loses
positive definiteness, judged statistically, and refused clearly when malformed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import roundoff
from roundoff.cases.tracks import load_track_families
from roundoff.cli import main
from roundoff.harness.tracking import plan_tracking, run_tracking
from roundoff.tracking import FAILED, NOT_PD, judge
from roundoff.tracking.user import register_filter

EXAMPLE = "examples.my_filter:ekf"


@pytest.fixture(scope="module")
def line():
    return load_track_families()["t_line"]


def _run(b, coupling, **kw):
    return roundoff.track(
        b.stations, b.ranges, b.x0, b.p0, dt=b.dt, q=b.q, sigma=b.sigma, coupling=coupling, **kw
    )


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_the_example_filter_runs_in_its_data_dtype_and_matches_our_ekf_statistically(line, dtype):
    b = line.generate(dtype, 0, count=6, steps=40)
    mine = _run(b, EXAMPLE, dtype=dtype)
    assert (mine.form, mine.dtype, mine.compute_dtype) == ("own", dtype, dtype)
    assert mine.states.shape == (6, 41, 6) and not mine.flags.any()
    ours = _run(b, "ekf", form="joseph", dtype=dtype)
    s_mine = judge.statistical(mine, b.states, b.stations, b.sigma)
    s_ours = judge.statistical(ours, b.states, b.stations, b.sigma)
    # The same EKF (all ranges at once vs one at a time): the same RMSE within 1%.
    assert s_mine.rmse[-1] == pytest.approx(s_ours.rmse[-1], rel=1e-2)
    assert np.isnan(mine.nis).all()  # not known for a user's filter


def test_the_example_filter_in_float32_differs_from_its_float64_twin(line):
    b = line.generate("float32", 0, count=4, steps=30)
    f32 = _run(b, EXAMPLE, dtype="float32")
    b64 = line.generate("float32", 0, count=4, steps=30)
    f64 = _run(b64, EXAMPLE, dtype="float64")  # the same float32 data, run in float64
    diff = np.abs(f32.states - f64.states).max()
    assert 0 < diff < 1e-2 * np.abs(f64.states).max()


def _stops_and_flips(stations, ranges, x0, p0, *, dt, q, sigma):
    """Track 1 gives NaN at step 5 only (finite again after: still failed from there);
    track 2's covariance is negated at step 3."""
    T = ranges.shape[1]
    states = np.repeat(x0[:, None, :], T + 1, axis=1)
    covs = np.repeat(p0[:, None], T + 1, axis=1)
    states[1, 5] = np.nan
    covs[2, 3] = -covs[2, 3]
    return states, covs


def test_a_filter_that_stops_is_failed_from_that_step_and_a_negated_p_is_not_pd(line):
    register_filter("stops_and_flips", _stops_and_flips)
    b = line.generate("float64", 0, count=4, steps=10)
    res = _run(b, "stops_and_flips")
    failed = (res.flags & FAILED) > 0
    assert failed[1].tolist() == [False] * 5 + [True] * 6
    assert not failed[[0, 2, 3]].any()  # the rest of the batch is unaffected
    not_pd = (res.flags & NOT_PD) > 0
    assert np.argwhere(not_pd).tolist() == [[2, 3]]
    assert np.isnan(res.states[1, 5:]).all() and np.isfinite(res.states[0]).all()
    num = judge.unreplayed(res)
    assert num.failed_at.tolist() == [11, 5, 11, 11]
    assert np.isinf(num.state_eu[1, 5:]).all() and np.isnan(num.state_eu[0]).all()


def _raises_on_the_second_track(stations, ranges, x0, p0, **kw):
    """Raises whenever the batch holds the second track (marked by its x0)."""
    if (x0[:, 0] == 12345.0).any():
        raise np.linalg.LinAlgError("Singular matrix")
    T = ranges.shape[1]
    return np.repeat(x0[:, None, :], T + 1, axis=1), np.repeat(p0[:, None], T + 1, axis=1)


def test_a_filter_that_raises_on_one_track_fails_that_track_only(line):
    register_filter("raises", _raises_on_the_second_track)
    b = line.generate("float64", 0, count=4, steps=6)
    x0 = b.x0.copy()
    x0[1, 0] = 12345.0
    with pytest.warns(RuntimeWarning, match="LinAlgError"):
        res = roundoff.track(
            b.stations, b.ranges, x0, b.p0, dt=b.dt, q=b.q, sigma=b.sigma, coupling="raises"
        )
    failed = ((res.flags & FAILED) > 0).all(axis=1)
    assert failed.tolist() == [False, True, False, False]
    assert np.isfinite(res.states[0]).all() and np.isnan(res.states[1]).all()


def _wrong_shape(stations, ranges, x0, p0, **kw):
    N, T, _ = ranges.shape
    return np.zeros((N, T, 6)), np.zeros((N, T + 1, 6, 6))


def _integers(stations, ranges, x0, p0, **kw):
    N, T, _ = ranges.shape
    return np.zeros((N, T + 1, 6), dtype=np.int64), np.zeros((N, T + 1, 6, 6))


def _one_array(stations, ranges, x0, p0, **kw):
    return np.zeros(3)


@pytest.mark.parametrize(
    "fn, error, says",
    [
        (_wrong_shape, ValueError, "states must have shape"),
        (_integers, TypeError, "float32 or float64"),
        (_one_array, TypeError, "(states, covariances)"),
    ],
)
def test_a_malformed_filter_output_is_refused_naming_the_filter(line, fn, error, says):
    register_filter(fn.__name__, fn)
    b = line.generate("float64", 0, count=2, steps=4)
    with pytest.raises(error, match=fn.__name__) as info:
        _run(b, fn.__name__)
    assert says in str(info.value)


def test_names_forms_and_arithmetic_a_user_filter_cannot_take(line):
    b = line.generate("float64", 0, count=2, steps=4)
    with pytest.raises(ValueError, match="built-in coupling"):
        register_filter("ekf", _stops_and_flips)
    with pytest.raises(TypeError, match="callable"):
        register_filter("not_callable", 3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"package\.module:function"):
        _run(b, "no_such_filter")
    with pytest.raises(ValueError, match="cannot import"):
        _run(b, "examples.my_filter:no_such_function")
    with pytest.raises(ValueError, match="form"):
        _run(b, EXAMPLE, form="ud")
    with pytest.raises(ValueError, match="compute_dtype"):
        _run(b, EXAMPLE, dtype="float32", compute_dtype="float64")


def test_the_sweep_puts_a_users_filter_beside_ours_without_mixed(line, tmp_path: Path):
    couplings, precisions = ["ekf", EXAMPLE], ["float32", "mixed"]
    blocks = plan_tracking([line], couplings, ["ud"], precisions, 3, 12, 1, "first")
    assert [(b.precision, b.coupling, b.form) for b in blocks] == [
        ("float32", "ekf", "ud"),
        ("float32", EXAMPLE, "own"),
        ("mixed", "ekf", "ud"),
    ]
    rows = run_tracking(blocks, tmp_path).to_pylist()
    mine = rows[1]
    assert np.isnan(mine["state_eu_end"]) and mine["truth_missing"] == 0
    assert mine["failed_tracks"] == 0 and np.isfinite(mine["rmse_over_pcrb"])
    assert np.isfinite(rows[0]["state_eu_end"])


def test_track_with_filter_on_the_cli_reports_it_in_its_own_section(capsys, tmp_path: Path):
    out = tmp_path / "run"
    argv = ["track", "--family", "t_line", "--filter", EXAMPLE, "--coupling", "ekf",
            "--form", "ud", "--precision", "float64", "--tracks", "3", "--steps", "12",
            "--values", "first", "--workers", "1", "--out", str(out),
            "--report", str(tmp_path / "rep")]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    row = next(line for line in text.splitlines() if EXAMPLE in line)
    assert "| own | — | — | — |" in row
    page = (tmp_path / "rep" / "README.md").read_text(encoding="utf-8")
    section = page.split("## Your filters", 1)[1]
    assert f"float64: `{EXAMPLE}` — median RMSE/PCRB" in section
    assert f"--filter {EXAMPLE}" in page  # the command that made it
    assert main([*argv[:3], "--filter", "nothing_here"]) == 2
    assert main([*argv[:3], "--filter", "examples.my_filter:nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("--filter" in e for e in err), err
