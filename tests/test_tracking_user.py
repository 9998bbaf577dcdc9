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


def _model_ekf(F: np.ndarray):
    """A float64 EKF (Joseph update, all anchors at once) whose motion model is F."""

    def run(stations, ranges, x0, p0, *, dt, q, sigma):
        N, T, n = ranges.shape
        eye = np.eye(3)
        cube, square = dt * dt * dt, dt * dt
        Q = q * np.block([[cube / 3 * eye, square / 2 * eye], [square / 2 * eye, dt * eye]])
        R = sigma * sigma * np.eye(n)
        x, P = x0.copy(), p0.copy()
        xs, Ps = np.empty((N, T + 1, 6)), np.empty((N, T + 1, 6, 6))
        xs[:, 0], Ps[:, 0] = x, P
        for k in range(T):
            x, P = x @ F.T, F @ P @ F.T + Q
            d = x[:, None, :3] - stations
            pred = np.sqrt((d * d).sum(axis=2))
            H = np.zeros((N, n, 6))
            H[..., :3] = d / pred[..., None]
            K = np.linalg.solve(H @ P @ H.transpose(0, 2, 1) + R, H @ P).transpose(0, 2, 1)
            x = x + (K @ (ranges[:, k] - pred)[..., None])[..., 0]
            A = np.eye(6) - K @ H
            P = A @ P @ A.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)
            xs[:, k + 1], Ps[:, k + 1] = x, P
        return xs, Ps

    return run


def test_a_filter_that_models_the_turn_reaches_the_pcrb_where_constant_velocity_cannot():
    """t_room6 turns at 0.5 rad/s; at q = 1e-4 our filters assume constant velocity. A
    user's EKF with the true dynamics (TrackBatch.true_model) is efficient and consistent
    (measured RMSE/PCRB 1.08, NEES in band 93% of steps); ours is 21 times the bound:
    the yardstick measures the model, as it should."""
    b = load_track_families()["t_room6"].generate("float64", 0, count=50, steps=200)
    F, _ = b.true_model()
    assert not np.allclose(F[3:, 3:], np.eye(3))  # the velocity turns
    register_filter("turn_aware", _model_ekf(F))
    ratio, band = {}, {}
    for name, form in (("turn_aware", None), ("ekf", "joseph")):
        res = _run(b, name, form=form)
        s = judge.statistical(res, b.states, b.stations, b.sigma, b.true_model())
        ratio[name], band[name] = s.rmse[-1] / s.pcrb[-1], s.consistent_share
    assert ratio["turn_aware"] <= 1.2 and band["turn_aware"] >= 0.8, (ratio, band)
    assert ratio["ekf"] >= 10 and band["ekf"] <= 0.1, (ratio, band)


def test_the_true_model_is_the_motion_that_made_the_states():
    """x_{k+1} − F x_k has the white-acceleration Q's variances (within 10% over 10⁴
    steps) for a turning family, whose constant-velocity residual does not."""
    b = load_track_families()["t_room6"].generate("float64", 0, count=50, steps=200)
    F, Q = b.true_model()
    w = b.states[:, 1:] - b.states[:, :-1] @ F.T
    assert np.allclose(w.reshape(-1, 6).var(axis=0), np.diag(Q), rtol=0.1)
    cv = F.copy()
    cv[3:, 3:] = np.eye(3)
    w_cv = b.states[:, 1:] - b.states[:, :-1] @ cv.T
    assert w_cv.reshape(-1, 6)[:, 3].var() > 10 * Q[3, 3]
    still = load_track_families()["t_line"].generate("float64", 0, count=2, steps=3)
    assert np.array_equal(still.true_model()[0][3:, 3:], np.eye(3))


def test_recommend_with_a_motion_model_judges_a_users_filter_beside_the_ranking(capsys):
    room4 = "0.5,0.5,2.7,9.5,0.5,0.3,9.5,7.5,2.7,0.5,7.5,0.3"
    argv = ["recommend", "--stations", room4, "--motion", "cv", "--sigma", "0.05",
            "--tracks", "4", "--steps", "20", "--coupling", "ekf", "--filter", EXAMPLE]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    head, mine = out.split("your filters", 1)
    assert EXAMPLE not in head  # not ranked among ours: its recursion is unknown
    row = next(line for line in mine.splitlines() if line.startswith(EXAMPLE)).split()
    assert row[1] == "float64" and row[2] == "0" and float(row[4]) > 0
    assert main([*argv[:-1], "examples.my_filter:nope"]) == 2
    assert "--filter" in capsys.readouterr().err
