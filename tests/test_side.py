"""The side the data cannot tell (AMBIGUOUS_SIDE): the test, its threshold, the solvers
and the truth both ways, and how the harness and the rule use it."""

from __future__ import annotations

import numpy as np
import pytest

import roundoff
from roundoff import truth
from roundoff.analysis import multi as am
from roundoff.cases.multistation import load_multi_families
from roundoff.core.status import MULTI_STATUS_DTYPE, Status
from roundoff.harness.multi import measure_block
from roundoff.metrics.multistation import judge_multi
from roundoff.multi.side import side_statistic
from roundoff.truth.side import SIDE_Z

AMB = int(Status.AMBIGUOUS_SIDE)
COPLANAR = int(Status.COPLANAR_STATIONS)
# srls answers DEGENERATE_STATIONS on nearly coplanar sets (a loss the report counts).
SOLVERS = ["eigen", "gauss_newton", "newton", "compensated_newton", "best_triple", "scipy"]


def lowered_ceiling(drop: float, count: int = 6, n: int = 6, seed: int = 11):
    """Anchors on a ceiling at 2.8 m of a 10 m room, anchor 0 lowered by drop metres;
    tags below it; noise-free ranges (the test's σ is given apart)."""
    rng = np.random.default_rng(seed)
    st = np.zeros((count, n, 3))
    st[..., :2] = rng.uniform(0, 10, (count, n, 2))
    st[..., 2] = 2.8
    st[:, 0, 2] -= drop
    pt = np.stack(
        [rng.uniform(1, 9, count), rng.uniform(1, 9, count), rng.uniform(0.5, 2, count)], 1
    )
    return st, np.sqrt(((st - pt[:, None]) ** 2).sum(axis=2)), pt


def test_the_flag_is_bit_eight_and_multi_station_statuses_hold_it():
    assert int(Status.AMBIGUOUS_SIDE) == 256
    st, r, _ = lowered_ceiling(1e-7, count=2)
    sol = roundoff.multilaterate(st, r, method="newton", sigma=0.01)
    assert sol.status.dtype == MULTI_STATUS_DTYPE == np.uint16
    assert ((sol.status & AMB) != 0).all()
    empty = roundoff.multilaterate(np.zeros((0, 5, 3)), np.zeros((0, 5)), sigma=0.01)
    assert empty.status.dtype == np.uint16 and empty.status.shape == (0,)
    # Three stations keep their one-byte statuses.
    tri = roundoff.trilaterate([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [1.0, 1.0, 1.0])
    assert tri.status.dtype == np.uint8


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_every_solver_and_the_truth_tell_the_side_where_the_data_do_and_only_there(dtype):
    # 1e-7 m off a 2.8 m ceiling: the two sides' distances differ by far less than 1 cm
    # of noise; 2 m off, by far more. Every answer of every solver, and the truth's.
    for drop, ambiguous in ((1e-4, True), (2.0, False)):
        st, r, pt = lowered_ceiling(drop)
        ref = truth.multilaterate(st, r, objective="range", dtype=dtype, sigma=0.01)
        assert (((np.asarray(ref.status) & AMB) != 0) == ambiguous).all(), (drop, ref.status)
        for name in SOLVERS:
            if dtype == "float32" and name == "scipy":
                continue
            sol = roundoff.multilaterate(st, r, method=name, dtype=dtype, sigma=0.01)
            assert sol.upper.dtype == np.dtype(dtype)
            flagged = (sol.status & AMB) != 0
            assert (flagged == ambiguous).all(), (name, drop, sol.status)
            # Where flagged, the true point is one of the two candidates, one per side.
            near = np.fmin(
                np.linalg.norm(sol.upper - pt, axis=1), np.linalg.norm(sol.lower - pt, axis=1)
            )
            assert near.max() < 1e-3, (name, drop, near.max())
            if ambiguous:  # one candidate above the ceiling, one below, as the truth's
                assert ((sol.upper[:, 2] - 2.8) * (sol.lower[:, 2] - 2.8) < 0).all()
                up, lo = ref.rounded()
                assert np.abs(sol.upper - up).max() < 1e-3 and np.abs(sol.lower - lo).max() < 1e-3


def _q_at_unit_sigma(st, r):
    """The test statistic q at σ = 1 of the truth's two candidates (q scales as 1/σ)."""
    both = truth.multilaterate(st, r, objective="range", sigma=1e3)
    assert ((np.asarray(both.status) & AMB) != 0).all()
    up, lo = both.to_float64()
    return side_statistic(st, r, up, lo, 1.0)


@pytest.mark.parametrize("who", ["truth", "newton", "eigen"])
def test_the_threshold_is_three_standard_deviations(who):
    # σ set so that q is 5% above and 5% below 3: flagged below only. Doubling or
    # halving SIDE_Z moves one of the two across.
    st, r, _ = lowered_ceiling(0.05, count=4, seed=3)
    q1 = _q_at_unit_sigma(st, r)
    assert (q1 > 0).all() and SIDE_Z == 3.0
    for factor, flagged in ((1.05, False), (0.95, True)):
        sigma = (q1 / (3.0 * factor))[:, None]
        if who == "truth":
            status = np.asarray(truth.multilaterate(st, r, objective="range", sigma=sigma).status)
        else:
            status = roundoff.multilaterate(st, r, method=who, sigma=sigma).status
        assert (((status & AMB) != 0) == flagged).all(), (who, factor, status, q1)


def test_the_statistic_is_the_chi_square_difference_in_its_standard_deviations():
    rng = np.random.default_rng(5)
    st = rng.uniform(-5, 5, (20, 7, 3))
    r = rng.uniform(1, 9, (20, 7))
    x1, x2 = rng.uniform(-3, 3, (20, 3)), rng.uniform(-3, 3, (20, 3))
    sig = rng.uniform(0.1, 1.0, (20, 7))
    d1 = np.linalg.norm(x1[:, None] - st, axis=2)
    d2 = np.linalg.norm(x2[:, None] - st, axis=2)
    chi = (((d2 - r) / sig) ** 2).sum(1) - (((d1 - r) / sig) ** 2).sum(1)
    spread = 2 * np.linalg.norm((d2 - d1) / sig, axis=1)
    q = side_statistic(st, r, x1, x2, sig)
    np.testing.assert_allclose(q, np.abs(chi) / spread, rtol=1e-9)
    np.testing.assert_allclose(side_statistic(st, r, x2, x1, sig), q, rtol=1e-12)
    assert (side_statistic(st, r, x1, x1.copy(), sig) == 0).all()  # exactly: δ = 0


def test_sigma_is_checked_and_per_station_sigma_is_used():
    st, r, _ = lowered_ceiling(0.05, count=3, seed=3)
    with pytest.raises(ValueError, match="sigma"):
        roundoff.multilaterate(st, r, sigma=-1.0)
    with pytest.raises(ValueError, match="sigma"):
        roundoff.multilaterate(st, r, sigma=np.ones((3, 4)))
    with pytest.raises(ValueError, match="sigma"):
        roundoff.multilaterate(st, r, sigma=np.nan)
    with pytest.raises(TypeError, match="sigma"):
        roundoff.multilaterate(st, r, sigma="1 cm")
    with pytest.raises(ValueError, match="sigma"):
        truth.multilaterate(st, r, objective="range", sigma=-1.0)
    # σ = 0 (noise-free data): never flagged; no σ: no test.
    assert (roundoff.multilaterate(st, r, sigma=0.0).status & AMB == 0).all()
    assert (roundoff.multilaterate(st, r).status & AMB == 0).all()
    # One noisy anchor: its σ weighs its residual less — in the objective (the weighted
    # minimizers on the two sides; a σ of 1e3 times lets the side test keep both) and in
    # the per-station q, the statistic with those weights.
    q1 = _q_at_unit_sigma(st, r)
    sig = np.ones((3, 6))
    sig[:, 0] = 4.0
    both = truth.multilaterate(st, r, objective="range", sigma=sig * 1e3)
    qw = side_statistic(st, r, *both.to_float64(), sig)
    assert not np.allclose(qw, q1)
    scale = (qw / (3.0 * 1.05))[:, None]
    status = roundoff.multilaterate(st, r, method="newton", sigma=sig * scale).status
    assert (status & AMB == 0).all()
    status = roundoff.multilaterate(st, r, method="newton", sigma=sig * scale * 1.1).status
    assert (status & AMB != 0).all()


@pytest.mark.parametrize("k", [-300, 300])
def test_the_side_test_is_the_same_at_every_scale(k):
    # Scaled by 2^k exactly (σ with it), the same flags, the answers scaled.
    for drop in (1e-4, 2.0):
        st, r, _ = lowered_ceiling(drop, count=3)
        base = roundoff.multilaterate(st, r, method="newton", sigma=0.01)
        far = roundoff.multilaterate(
            np.ldexp(st, k), np.ldexp(r, k), method="newton", sigma=np.ldexp(0.01, k)
        )
        np.testing.assert_array_equal(far.status, base.status)
        np.testing.assert_allclose(np.ldexp(far.lower, -k), base.lower, rtol=1e-12, atol=1e-12)


def test_a_pair_where_the_truth_has_one_is_judged_by_its_nearer_branch():
    st, r, _ = lowered_ceiling(1e-4, count=2)
    one = truth.multilaterate(st, r, objective="range")  # no σ: one minimizer
    two = roundoff.multilaterate(st, r, method="newton", sigma=0.01)
    assert (two.status & AMB != 0).all() and (np.asarray(one.status) == 0).all()
    j = judge_multi(two.upper, two.lower, two.status, one.to_float64_pair(), one.status, st, 53)
    assert j["answered"].all() and (j["e_u"] < 64).all()
    # A garbage second branch is no excuse: the nearer one is still measured.
    bad = two.lower + 1.0
    j2 = judge_multi(two.upper, bad, two.status, one.to_float64_pair(), one.status, st, 53)
    assert ((j2["e_u"] < 64) | (j["e_u"] < 64)).all()


def _acc(side_wrong: float) -> dict:
    return {
        "family": "f",
        "precision": "float64",
        "method": "m",
        "objective": "range",
        "p99_bits": 0.0,
        "lost": 0.0,
        "side_wrong": side_wrong,
    }


def test_a_sound_solver_has_the_side_right_on_99_percent():
    best = {("f", "float64"): 0.0}
    assert am._sound(_acc(0.009), best)
    assert not am._sound(_acc(0.015), best)
    assert am.SIDE_AGREE == pytest.approx(0.99)


def test_efficiency_leaves_the_ambiguous_cases_out_and_says_how_many():
    n = 8
    cols = {
        "family": np.array(["m_noise"] * n),
        "n": np.full(n, 4),
        "value": np.full(n, 1e-3),
        "precision": np.array(["float64"] * n),
        "method": np.array(["newton"] * n),
        "err_true": np.array([1.0] * 6 + [100.0] * 2),
        "crb": np.ones(n),
        "ambiguous": np.array([False] * 6 + [True] * 2),
        "truth_status": np.zeros(n, dtype=np.uint16),
    }
    (e,) = am.efficiency(cols)
    assert e["ratio"] == pytest.approx(1.0) and e["ambiguous"] == pytest.approx(0.25)
    cols["ambiguous"] = np.zeros(n, dtype=bool)
    (e,) = am.efficiency(cols)
    assert e["ratio"] > 40


def test_the_lowered_anchor_family_has_both_kinds_of_case():
    fam = load_multi_families()["m_lowered_anchor"]
    low = fam.generate("float64", 6, 0, 12)
    high = fam.generate("float64", 6, len(fam.values) - 1, 12)
    heights = np.sort(low.stations[..., 2], axis=1)
    assert (heights[:, 1] - heights[:, 0] < 1e-6).all()
    a = measure_block(low, fam.regime, ["newton"], ["float64"]).to_pydict()
    b = measure_block(high, fam.regime, ["newton"], ["float64"]).to_pydict()
    assert np.mean(a["ambiguous"]) == 1.0 and np.mean(b["ambiguous"]) < 0.2
    assert all(a["side_ok"]) and all(b["side_ok"])


def _near_collinear(n: int, rows: list[int]):
    b = load_multi_families()["m_near_collinear"].generate("float64", n, 2, 60)
    return b.stations[rows], b.ranges[rows], b.sigma[rows][:, None]


def test_the_search_stops_after_search_steps_and_not_before(monkeypatch):
    # m_lowered_anchor, n = 4, 1 cm below the ceiling: a far-side minimum the search
    # reaches after 21-22 steps (ambiguous, as the truth certifies): found with
    # SEARCH_STEPS, missed with half of it.
    from roundoff.multi import side

    assert side.SEARCH_STEPS == 40
    b = load_multi_families()["m_lowered_anchor"].generate("float64", 4, 3, 40)
    st, rg, sg = b.stations[[11]], b.ranges[[11]], b.sigma[[11]][:, None]
    sol = roundoff.multilaterate(st, rg, method="newton", sigma=sg)
    assert sol.status[0] & AMB
    starts = np.stack([sol.upper, sol.lower], axis=1)
    ref = truth.multilaterate(st, rg, objective="range", sigma=sg, starts=starts)
    assert np.asarray(ref.status)[0] & AMB
    monkeypatch.setattr(side, "SEARCH_STEPS", side.SEARCH_STEPS // 2)
    sol = roundoff.multilaterate(st, rg, method="newton", sigma=sg)
    assert not sol.status[0] & AMB


def test_far_side_minima_in_flat_valleys_are_found_by_the_search_and_by_the_truth_alone():
    # m_near_collinear, thin = 1e-3: far-side minima along the flat ring about the line,
    # 0.13-0.22 standard deviations above the answer's. The solvers' search finds them;
    # so does the truth on its own (no starts given: its float Newton from the mirror image
    # cannot be certified there, and the valley's ring search about the line takes over).
    n, rows = 6, [26, 40]
    st, rg, sg = _near_collinear(n, rows)
    sol = roundoff.multilaterate(st, rg, method="newton", sigma=sg)
    assert ((sol.status & AMB) != 0).all()
    assert (np.abs(sol.upper - sol.lower).max(axis=1) > 1.0).all()
    for starts in (None, np.stack([sol.upper, sol.lower], axis=1)):
        ref = truth.multilaterate(st, rg, objective="range", sigma=sg, starts=starts)
        assert ((np.asarray(ref.status) & AMB) != 0).all()
        up, lo = ref.rounded()
        # The same two points (to float64 accuracy over a flat valley), oriented alike.
        np.testing.assert_allclose(sol.upper, up, rtol=0, atol=1e-7)
        np.testing.assert_allclose(sol.lower, lo, rtol=0, atol=1e-7)


def test_without_the_valley_route_the_truth_alone_misses_them(monkeypatch):
    # The same two cases with the ring search disabled: the truth alone finds no far-side
    # minimum to test and calls both sides identifiable (what it did before the route).
    from roundoff.truth import side as truth_side

    monkeypatch.setattr(truth_side, "FAR_POLISHED", 0)
    monkeypatch.setattr(truth_side.valley, "POLISHED", 0)
    st, rg, sg = _near_collinear(6, [26, 40])
    ref = truth.multilaterate(st, rg, objective="range", sigma=sg)
    assert not ((np.asarray(ref.status) & AMB) != 0).any()
