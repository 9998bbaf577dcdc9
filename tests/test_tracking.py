"""Tracking: the filters' forms against their exact recursion, the failure rule, the
float32 paths, the families, and the statistical yardsticks (χ² band, PCRB)."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import mpmath
import numpy as np
import pytest

from roundoff.cases.files import FamilyError
from roundoff.cases.tracks import load_track_families, parse_track_family
from roundoff.tracking import COUPLINGS, FAILED, FORMS, NO_FIX, NOT_PD, judge, track
from roundoff.tracking.unscented import UKF_FORMS, downdate
from roundoff.truth import tracking as exact

FAMILIES = load_track_families()


def _run(batch, dtype="float64", **kw):
    kw.setdefault("coupling", "ekf")
    kw.setdefault("form", "ud")
    return track(
        batch.stations, batch.ranges.astype(dtype), batch.x0, batch.p0,
        dt=batch.dt, q=batch.q, sigma=batch.sigma, dtype=dtype, **kw,
    )  # fmt: skip


def _first_steps(inputs, steps):
    """The inputs of a filter's first ``steps`` steps (a shorter exact recursion)."""
    cut = {k: getattr(inputs, k)[:, :steps] for k in ("z", "R", "used", "ranges")
           if getattr(inputs, k) is not None}  # fmt: skip
    return dataclasses.replace(inputs, **cut)


@pytest.fixture(scope="module")
def room():
    return FAMILIES["t_room6"].generate("float64", 0, count=3, steps=30)


def test_the_families_are_the_same_bits_and_the_first_tracks_of_a_larger_run(room):
    again = FAMILIES["t_room6"].generate("float64", 0, count=5, steps=30)
    assert np.array_equal(again.states[:3], room.states)
    assert np.array_equal(again.ranges[:3], room.ranges)
    assert np.array_equal(again.x0[:3], room.x0)
    f32 = FAMILIES["t_room6"].generate("float32", 0, count=3, steps=30)
    assert f32.ranges.dtype == np.float32 and room.ranges.dtype == np.float64
    # The ranges are the distances plus the stated noise (σ_r = 5 cm here).
    d = np.linalg.norm(room.states[:, 1:, None, :3] - room.stations[:, None], axis=3)
    resid = (room.ranges - d) / room.sigma
    assert 0.8 < resid.std() < 1.2 and abs(resid.mean()) < 0.1


def test_a_family_file_mistake_names_the_key():
    base = {"name": "t_x", "layout": "room", "seed": 1}
    parse_track_family(base)
    for bad, key in [
        ({"layout": "attic"}, "layout"),
        ({"motion": "jump"}, "motion"),
        ({"anchors": 2}, "anchors"),
        ({"dt": 0}, "dt"),
        ({"noise": -1.0}, "noise"),
        ({"prior_position": 0}, "prior_position"),
        ({"sweep": {"parameter": "colour", "values": [1]}}, "sweep"),
        ({"colour": 1}, "unknown"),
    ]:
        with pytest.raises(FamilyError, match=key):
            parse_track_family({**base, **bad}, "f.toml")
    with pytest.raises(FamilyError, match="seed"):
        parse_track_family({"name": "t_x", "layout": "room"})


@pytest.mark.parametrize("coupling", ["ekf", "loose"])
def test_float32_runs_in_float32_and_differs_from_its_float64_twin(room, coupling):
    r32 = _run(room, "float32", coupling=coupling, form="conventional")
    r64 = _run(room, "float64", coupling=coupling, form="conventional")
    mixed = _run(room, "float32", coupling=coupling, form="conventional", compute_dtype="float64")
    assert r32.inputs.F.dtype == np.float32 and r32.inputs.P0.dtype == np.float32
    assert r32.inputs.x0.dtype == np.float32 and r32.compute_dtype == "float32"
    assert mixed.inputs.F.dtype == np.float64 and mixed.dtype == "float32"
    data = r32.inputs.ranges if coupling == "ekf" else r32.inputs.z
    assert data.dtype == np.float32
    diff = np.abs(r32.states - r64.states).max()
    assert 0 < diff < 1e-3  # float32 rounding shows, and stays at float32's level
    assert 0 < np.abs(mixed.states - r64.states).max()


def test_the_exact_recursions_agree_rational_and_at_two_precisions(room):
    # float32 inputs: the rationals stay small enough for a quick test (6 steps).
    loose = _run(room, "float32", coupling="loose", form="conventional")
    (x_hi, x_lo, P_hi, P_lo), agree = exact.replay(loose.inputs, tracks=[0], prec=256)
    assert agree.all()
    xs, Ps = exact.recursion(_first_steps(loose.inputs, 6), 0, exact=True)
    for k in (1, 3, 6):
        for i in range(6):
            got = Fraction(x_hi[0, k, i]) + Fraction(x_lo[0, k, i])
            assert abs(got - xs[k][i]) <= abs(xs[k][i]) * Fraction(1, 2**100)
        for i, j in ((0, 0), (0, 3), (5, 5)):
            got = Fraction(P_hi[0, k, i, j]) + Fraction(P_lo[0, k, i, j])
            assert abs(got - Ps[k][i][j]) <= abs(Ps[k][i][j]) * Fraction(1, 2**100)
    ekf = _run(room, coupling="ekf", form="conventional")
    (x_hi, x_lo, _, _), agree = exact.replay(ekf.inputs, tracks=[1], prec=256)
    assert agree.all()
    with mpmath.workprec(1024):
        xs, _ = exact.recursion(ekf.inputs, 1)
        for k in (1, 20, 30):
            for i in range(6):
                got = mpmath.mpf(x_hi[0, k, i]) + mpmath.mpf(x_lo[0, k, i])
                assert abs(got - xs[k][i]) <= abs(xs[k][i]) * mpmath.ldexp(1, -100)


@pytest.mark.parametrize("coupling", ["ekf", "loose", "loose_debiased", "ukf"])
@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_every_form_stays_near_the_exact_recursion_on_a_benign_family(room, coupling, dtype):
    """Every form's state and covariance within 300 u of the exact recursion of its own
    inputs at each of the first 15 steps (observed: at most ~30 u); 1e3 u for the UKF's
    covariance (observed at most 345 u over these steps, float32 square-root UKF)."""
    for form in UKF_FORMS if coupling == "ukf" else FORMS:
        res = _run(room, dtype, coupling=coupling, form=form)
        # The first 15 steps of one track (the whole track's e_u was measured: ~30 u).
        truth = exact.replay(_first_steps(res.inputs, 15), tracks=[2], prec=200)
        short = dataclasses.replace(
            res,
            states=res.states[:, :16],
            covariances=res.covariances[:, :16],
            flags=res.flags[:, :16],
        )
        num = judge.numerical(short, truth, [2])
        assert (num.truth_missing == 0).all()
        assert np.nanmax(num.state_eu) < 300, (form, np.nanmax(num.state_eu))
        bound = 1e3 if coupling == "ukf" else 300
        assert np.nanmax(num.cov_eu) < bound, (form, np.nanmax(num.cov_eu))
        assert (num.failed_at == 16).all() and (num.not_pd_steps == 0).all()
        assert not (res.flags & (NOT_PD | FAILED)).any()


def test_conventional_float32_loses_positive_definiteness_where_ud_and_sqrt_do_not():
    """A vague prior (10 m) met by 1 mm ranges (t_acquire, seed 8007): the conventional
    update P − K h P cancels catastrophically in float32 and the filter stops; the UD
    and square-root forms stay positive definite and within 2e4 u of the exact
    recursion at every step."""
    b = FAMILIES["t_acquire"].generate("float64", 0, count=20, steps=40)
    conv = _run(b, "float32", form="conventional")
    lost = ((conv.flags & NOT_PD) > 0).any(axis=1)
    failed = ((conv.flags & FAILED) > 0).any(axis=1)
    assert lost.sum() >= 10 and failed.sum() >= 10
    for form in ("ud", "sqrt"):
        good = _run(b, "float32", form=form)
        assert not (good.flags & (NOT_PD | FAILED)).any(), form
        num = judge.numerical(good, exact.replay(good.inputs, tracks=[0], prec=200), [0])
        # The first update of a 10 m prior by 1 mm ranges is ill-conditioned in any
        # form (observed: ud 2.4e3 u in its state at step 1, then ~100 u; sqrt 4e3 u
        # over the track); finite and bounded, where the conventional form is lost.
        assert np.nanmax(num.state_eu) < 2e4 and np.nanmax(num.cov_eu) < 2e4
    # The conventional form's lost tracks count as infinitely wrong from their failure on.
    k = int(np.flatnonzero(failed)[0])
    num = judge.numerical(conv, exact.replay(conv.inputs, tracks=[k], prec=200), [k])
    first = int(num.failed_at[0])
    assert first <= 40 and np.isinf(num.state_eu[0, first:]).all()
    assert np.isnan(conv.states[k, first:]).all()


def test_a_bad_track_fails_alone_and_the_others_are_unchanged(room):
    ranges = room.ranges.copy()
    ranges[1, 9, 2] = np.nan
    st = dict(dt=room.dt, q=room.q, sigma=room.sigma)
    ekf = track(room.stations, ranges, room.x0, room.p0, **st)
    clean = track(room.stations, room.ranges, room.x0, room.p0, **st)
    assert (ekf.flags[1, 10:] & FAILED).all() and not (ekf.flags[1, :10] & FAILED).any()
    assert np.isnan(ekf.states[1, 10:]).all()
    keep = [0, 2]
    assert np.array_equal(ekf.states[keep], clean.states[keep])
    assert np.array_equal(ekf.covariances[keep], clean.covariances[keep])
    # Loosely coupled: that epoch's fix has no answer; the epoch is skipped, not fatal.
    loose = track(room.stations, ranges, room.x0, room.p0, coupling="loose", **st)
    assert loose.flags[1, 10] & NO_FIX and not (loose.flags[1] & FAILED).any()
    assert np.isfinite(loose.states[1]).all()


def test_malformed_arguments_raise_naming_them(room):
    st = dict(dt=room.dt, q=room.q, sigma=room.sigma)
    with pytest.raises(ValueError, match="stations"):
        track(room.stations[:, :2], room.ranges, room.x0, room.p0, **st)
    with pytest.raises(ValueError, match="ranges"):
        track(room.stations, room.ranges[:, :, :2], room.x0, room.p0, **st)
    with pytest.raises(ValueError, match="x0"):
        track(room.stations, room.ranges, room.x0[:, :3], room.p0, **st)
    with pytest.raises(ValueError, match="p0"):
        track(room.stations, room.ranges, room.x0, room.p0[:3], **st)
    with pytest.raises(ValueError, match="coupling"):
        track(room.stations, room.ranges, room.x0, room.p0, coupling="tight", **st)
    with pytest.raises(ValueError, match="form"):
        track(room.stations, room.ranges, room.x0, room.p0, form="cholesky", **st)
    with pytest.raises(ValueError, match="sigma"):
        track(room.stations, room.ranges, room.x0, room.p0, dt=0.1, q=0.01, sigma=0.0)
    with pytest.raises(ValueError, match="dtype"):
        track(room.stations, room.ranges, room.x0, room.p0, dtype="float16", **st)
    assert COUPLINGS == ("loose", "loose_debiased", "ekf", "ukf")


@pytest.mark.parametrize("dof", [60, 600, 6000, 60000])
def test_the_chi2_band_is_scipys_to_a_thousandth(dof):
    from scipy.stats import chi2

    low, high = judge.chi2_interval(dof)
    assert low == pytest.approx(chi2.ppf(0.025, dof), rel=1e-3)
    assert high == pytest.approx(chi2.ppf(0.975, dof), rel=1e-3)
    # A 90% band is narrower: the constant is the 95% one.
    assert high > chi2.ppf(0.95, dof) * (1 + 1e-4)


def test_the_pcrb_is_the_information_filter_of_the_true_geometry(room):
    """For linear dynamics the recursive PCRB is the Kalman covariance with every range
    linearized at the true point (one track: the expectation is that track's own)."""
    one = slice(0, 1)
    inputs = _run(room).inputs
    F, Q = inputs.F.astype(np.float64), inputs.Q.astype(np.float64)
    bound = judge.pcrb(room.states[one], room.stations[one], room.sigma, F, Q, np.diag(room.p0))
    P = np.diag(room.p0)
    for k in range(1, room.states.shape[1]):
        P = F @ P @ F.T + Q
        d = room.states[0, k, :3] - room.stations[0]
        H = np.zeros((d.shape[0], 6))
        H[:, :3] = d / np.linalg.norm(d, axis=1)[:, None]
        S = H @ P @ H.T + room.sigma**2 * np.eye(d.shape[0])
        P = P - P @ H.T @ np.linalg.solve(S, H @ P)
        assert bound[k] == pytest.approx(np.sqrt(np.trace(P[:3, :3])), rel=1e-8)


def test_the_ekf_is_consistent_and_efficient_on_a_benign_family():
    """t_precise (4 anchors, 1 mm, q = 0.01): after the start-up transient the EKF's
    ANEES is inside the 95% band on most steps and its RMSE within 30% of the PCRB."""
    b = FAMILIES["t_precise"].generate("float64", 0, count=100, steps=200)
    res = _run(b)
    s = judge.statistical(res, b.states, b.stations, b.sigma)
    late = slice(100, None)
    inside = (s.anees[late] >= s.band[0][late]) & (s.anees[late] <= s.band[1][late])
    assert inside.mean() >= 0.6
    ratio = s.rmse[late] / s.pcrb[late]
    assert 0.8 < np.median(ratio) < 1.3
    assert (s.pcrb[1:] <= s.pcrb[0]).all()


def test_the_ukf_stops_where_its_sigma_points_need_a_cholesky_of_a_lost_p():
    """FilterPy's "not positive definite" (t_acquire, float32): the UKF's Cholesky of P
    fails on most tracks, in the square-root UKF a rank-one downdate does; in float64
    neither, and its exact recursion answers."""
    b = FAMILIES["t_acquire"].generate("float64", 0, count=20, steps=40)
    for form, least in (("conventional", 15), ("sqrt", 5)):
        lost = ((_run(b, "float32", coupling="ukf", form=form).flags & FAILED) > 0).any(axis=1)
        assert lost.sum() >= least, form
        r64 = _run(b, "float64", coupling="ukf", form=form)
        assert not (r64.flags & FAILED).any()
    _, agree = exact.replay(_first_steps(r64.inputs, 15), tracks=[0], prec=200)
    assert agree.all()
    with pytest.raises(ValueError, match="not defined for the ukf"):
        _run(b, coupling="ukf", form="ud")


def test_a_rank_one_downdate_is_exact_where_it_exists_and_fails_where_not():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 5, 5))
    P = A @ np.swapaxes(A, 1, 2) + 5 * np.eye(5)
    L = np.linalg.cholesky(P)
    v = 0.5 * rng.standard_normal((4, 5))
    new, ok = downdate(L, v)
    assert ok.all()
    want = P - v[:, :, None] * v[:, None, :]
    assert np.abs(new @ np.swapaxes(new, 1, 2) - want).max() < 1e-12 * np.abs(P).max()
    # v = twice the first column of L: P − v vᵀ is indefinite.
    _, ok = downdate(L, 2 * L[:, :, 0])
    assert not ok.any()


def test_filterpy_on_the_same_inputs_meets_the_same_exact_recursion():
    """FilterPy's KalmanFilter, SquareRootKalmanFilter and ExtendedKalmanFilter, and
    pykalman's KalmanFilter, fed what our loose and EKF filters ran on, stay within tens
    of u of our exact recursion on a benign family, and FilterPy's UKF within 1e4 u of the
    exact recursion of its own; on t_acquire its EKF (the conventional update) is 1e8 u
    off, as our conventional form is, where our UD form is 1e4 u off at most: an
    independent implementation of the same formulation shows the same error."""
    pytest.importorskip("filterpy")
    pytest.importorskip("pykalman")
    from roundoff.tracking.peers import PEERS, run_peer

    b = FAMILIES["t_room6"].generate("float64", 0, count=2, steps=30)
    base = {c: _run(b, coupling=c, form="conventional") for c in ("loose", "ekf", "ukf")}
    for peer, coupling in PEERS.items():
        res = run_peer(peer, base[coupling].inputs)
        assert not (res.flags & FAILED).any(), peer
        num = judge.numerical(res, exact.replay(res.inputs, tracks=[0], prec=200), [0])
        # FilterPy's UKF predicts by the unscented transform (its own recursion, replayed
        # as such): observed 933 u and 8.1e3 u, where our UKF is 18 u and 572 u.
        bound = (1e4, 1e5) if peer == "filterpy_ukf" else (100, 100)
        assert np.nanmax(num.state_eu) < bound[0] and np.nanmax(num.cov_eu) < bound[1], peer
    # Its recursion is not ours: in exact arithmetic they part by its weights' rounding.
    fp_ukf = run_peer("filterpy_ukf", base["ukf"].inputs).inputs
    (fx, _, _, _), _ = exact.replay(fp_ukf, tracks=[0], prec=200)
    (ox, _, _, _), _ = exact.replay(base["ukf"].inputs, tracks=[0], prec=200)
    assert fp_ukf.ukf_predict == "unscented" and base["ukf"].inputs.ukf_predict == "linear"
    assert 1e-30 < np.abs(fx - ox).max() / np.abs(ox).max() < 1e-12
    acq = FAMILIES["t_acquire"].generate("float64", 0, count=1, steps=40)
    ours = {f: _run(acq, form=f) for f in ("conventional", "ud")}
    peer = run_peer("filterpy_ekf", ours["conventional"].inputs)
    truth = exact.replay(peer.inputs, tracks=[0], prec=200)
    fp = np.nanmax(judge.numerical(peer, truth, [0]).state_eu)
    conv = np.nanmax(judge.numerical(ours["conventional"], truth, [0]).state_eu)
    ud = np.nanmax(judge.numerical(ours["ud"], truth, [0]).state_eu)
    assert fp > 1e6 and conv > 1e6 and ud < 1e5  # observed 3.9e8, 1.4e9, 8.7e3
    with pytest.raises(ValueError, match="inputs"):
        run_peer("filterpy_kf", base["ekf"].inputs)


def test_roundoff_track_writes_its_table_and_resumes_without_measuring_again(
    tmp_path, capsys, monkeypatch
):
    from roundoff.cli import main
    from roundoff.harness import tracking as harness_tracking

    argv = ["track", "--family", "t_acquire", "--values", "first", "--tracks", "6"]
    argv += ["--steps", "30", "--truth-tracks", "1", "--precision", "float32"]
    argv += ["--coupling", "ekf", "--form", "conventional", "--form", "ud", "--peers"]
    argv += ["--workers", "1", "--out", str(tmp_path / "run")]
    assert main(argv) == 0
    first = capsys.readouterr().out
    lines = [line for line in first.splitlines() if line.startswith("| t_acquire")]
    assert len(lines) == 3  # ekf conventional, FilterPy's EKF beside it, ekf ud
    by_form = {line.split(" | ")[5]: line.split(" | ") for line in lines}
    assert by_form["conventional"][6] == "inf" and int(by_form["conventional"][10]) > 0
    assert float(by_form["ud"][6]) < 1e4 and by_form["ud"][10] == "0"
    assert by_form["filterpy"][3] == "float64"  # FilterPy computes in float64
    assert (tmp_path / "run" / "tracking.parquet").is_file()

    def never(*a, **k):
        raise AssertionError("a stored block was measured again")

    monkeypatch.setattr(harness_tracking, "measure_block", never)
    assert main(argv) == 0
    assert capsys.readouterr().out == first


def test_roundoff_track_is_the_tracking_entry_point():
    import roundoff
    import roundoff.tracking

    assert roundoff.track is roundoff.tracking.track
    with pytest.raises(AttributeError, match="no attribute"):
        roundoff.no_such_thing  # noqa: B018


@pytest.mark.parametrize("form", ["ud", "sqrt"])
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_the_compiled_ekf_is_the_numpy_form_bit_for_bit(dtype, form):
    """Every family's first value, a track made to fail (a NaN range), float32 and float64:
    the same states, covariances, flags and NIS, to the bit."""
    for name in ("t_room6", "t_acquire", "t_far", "t_cross"):
        b = FAMILIES[name].generate("float64", 0, count=4, steps=25)
        ranges = b.ranges.astype(dtype)
        ranges[2, 7, 1] = np.nan
        kw = dict(dt=b.dt, q=b.q, sigma=b.sigma, form=form, dtype=dtype)
        fast = track(b.stations, ranges, b.x0, b.p0, engine="compiled", **kw)
        slow = track(b.stations, ranges, b.x0, b.p0, **kw)
        for key in ("states", "covariances", "flags", "nis"):
            assert np.array_equal(getattr(fast, key), getattr(slow, key), equal_nan=True), key
        assert (fast.flags[2, 8:] & FAILED).all() and fast.inputs.F.dtype == np.dtype(dtype)
    with pytest.raises(ValueError, match="compiled"):
        _run(b, form="joseph", engine="compiled")


def test_the_bias_rule_decides_at_two_standard_errors_and_not_before():
    from roundoff.tracking.verdicts import Z_BIAS, paired_verdict

    base = np.array([-1.0, 1.0] * 50)  # mean 0, se = sd/√n
    se = base.std(ddof=1) / np.sqrt(base.size)
    for shift, want in ((-1.05, "matters"), (-0.95, "cannot tell"), (1.05, "harms")):
        verdict, _mean, got_se = paired_verdict(base + shift * Z_BIAS * se)
        assert verdict == want and got_se == pytest.approx(se)
    assert Z_BIAS == 2.0


def test_the_ranking_rule_drops_any_formulation_that_lost_a_track():
    from roundoff.tracking.verdicts import RMSE_TIE, rank_formulations

    def row(coupling, form, ratio, eu, failed=0, notpd=0, speed=1.0):
        return dict(precision="float32", coupling=coupling, form=form, state_eu_max=eu,
                    nees_in_band=0.5, failed_tracks=failed, not_pd_steps=notpd,
                    steps_per_second=speed, rmse_over_pcrb=ratio)  # fmt: skip

    rows = [
        row("ukf", "conventional", 1.0, 10.0, failed=1),  # the most efficient, but lost one
        row("ekf", "ud", 2.0, 50.0),
        row("ekf", "sqrt", 2.0 * RMSE_TIE * 0.99, 10.0),  # within the tie: e_u decides
        row("loose", "ud", 2.0 * RMSE_TIE * 1.01, 1.0),  # just outside it
    ]
    order = [(e["coupling"], e["form"]) for e in rank_formulations(rows, "float32")]
    assert order == [("ekf", "sqrt"), ("ekf", "ud"), ("loose", "ud"), ("ukf", "conventional")]


def test_the_tracking_report_writes_its_sections(tmp_path):
    from roundoff.report.tracking import build

    fams = {k: FAMILIES[k] for k in ("t_acquire",)}
    rows = [
        dict(family="t_acquire", value=1e-10, precision="float32", arithmetic="float32",
             coupling="ekf", form=form, state_eu_end=eu, cov_eu_end=eu, state_eu_max=eu,
             not_pd_steps=0 if eu < 1e9 else 9, failed_tracks=0 if eu < 1e9 else 3,
             nees_in_band=0.5, rmse_over_pcrb=1.2, truth_missing=0, steps_per_second=1e5)
        for form, eu in (("ud", 100.0), ("conventional", float("inf")))
    ]  # fmt: skip
    sections = build(rows, fams, "roundoff track --family t_acquire")
    titles = [s.title for s in sections]
    assert titles[:3] == [
        "Tracking: Kalman filters over range tracks",
        "Recommendation",
        "Anticipating the bias",
    ]
    text = " ".join(b for s in sections for b in s.blocks if isinstance(b, str))
    assert "**float32**: use `ekf` in the `ud` form" in text
    names = {b.name for s in sections for b in s.blocks if hasattr(b, "png")}
    assert {"tracking_min_eigenvalue.png", "tracking_error.png", "tracking_nees.png"} <= names


def test_the_replay_agreement_threshold_is_prec_minus_64_bits(room, monkeypatch):
    """Two precisions that differ by 0.9 of 2^-(prec - 64) of a step's largest entry
    agree there, by 1.1 of it do not (and the other steps are untouched)."""
    res = _run(room, coupling="ekf", form="conventional")
    real = exact.recursion
    for delta, want in ((0.9, True), (1.1, False)):

        def fake(inputs, track, exact_arithmetic=False, delta=delta):
            xs, Ps = real(inputs, track)
            if mpmath.mp.prec == 200:
                size = max(abs(v) for v in xs[5])
                xs[5] = [xs[5][0] + delta * mpmath.ldexp(size, -(200 - 64))] + xs[5][1:]
            return xs, Ps

        monkeypatch.setattr(exact, "recursion", fake)
        _, agree = exact.replay(_first_steps(res.inputs, 8), tracks=[0], prec=200)
        assert bool(agree[0, 5]) is want
        assert agree[0, :5].all() and agree[0, 6:].all()
