"""Per-anchor weights, wᵢ ∝ 1/σᵢ²: in the truth (exact: integer weights are stations
counted that many times), in the solvers that weigh, in the CRB, and on the family
whose anchors differ; an equal-σ case is solved exactly as without weights."""

from __future__ import annotations

import numpy as np
import pytest

import roundoff
from roundoff import truth
from roundoff.cases.multistation import FamilyError, load_multi_families, parse_multi_family
from roundoff.core.inputs import station_weights
from roundoff.core.status import Status
from roundoff.metrics.multistation import crb
from roundoff.multi import get_multi_method, multi_method_names

WEIGHING = [m for m in multi_method_names() if get_multi_method(m).weighted]
#: σ per station: weights (σ_min/σᵢ)² = 1/4, 1/4, 1/16, 1/4, 1 — ∝ 4, 4, 1, 4, 16.
SIGMA = np.array([1.0, 1.0, 2.0, 1.0, 0.5])
COUNTS = [4, 4, 1, 4, 16]


def _cases(seed: int, dtype: str, N: int = 6) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    st = rng.uniform(-5, 5, (N, 5, 3)).astype(dtype).astype(np.float64)
    p = rng.uniform(-2, 2, (N, 3))
    rg = np.sqrt(((st - p[:, None]) ** 2).sum(-1)) + rng.normal(0, 0.05, (N, 5))
    return st, rg.astype(dtype).astype(np.float64)


def _replicated(st: np.ndarray, rg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    idx = np.repeat(np.arange(5), COUNTS)
    return st[:, idx], rg[:, idx]


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("objective", ["squared", "range"])
@pytest.mark.parametrize("seed", [3, 11])
def test_the_weighted_truth_is_the_truth_of_the_stations_counted_by_their_weights(
    seed, objective, dtype
):
    """Σ Wᵢρᵢ² with integer Wᵢ is the unweighted objective of station i taken Wᵢ times:
    the two exact minimizers agree to the last bit of their double-double. (σ scaled
    by 1e-9: no side test can flag these well-spread cases.)"""
    st, rg = _cases(seed, dtype)
    weighted = truth.multilaterate(st, rg, objective=objective, dtype=dtype, sigma=SIGMA * 1e-9)
    rst, rrg = _replicated(st, rg)
    counted = truth.multilaterate(rst, rrg, objective=objective, dtype=dtype)
    plain = truth.multilaterate(st, rg, objective=objective, dtype=dtype)
    assert (weighted.status == 0).all() and (counted.status == 0).all()
    (wh, wl), _ = weighted.to_float64_pair()
    (ch, cl), _ = counted.to_float64_pair()
    assert np.array_equal(wh, ch) and np.array_equal(wl, cl)
    # ... and the weights matter: the unweighted minimizer is elsewhere.
    assert np.abs(plain.to_float64()[0] - wh).max() > 1e-4


def test_equal_sigma_gives_no_weights_and_the_same_bits_in_any_batch():
    st, rg = _cases(5, "float64", N=4)
    assert station_weights(np.full((4, 5), 0.01), np.float64)[0] is None
    sig = np.tile(SIGMA * 1e-9, (4, 1))
    sig[1] = 1e-9  # an equal-σ case among weighted ones
    for name in WEIGHING:
        m = get_multi_method(name)
        obj = m.objectives[0]
        alone = roundoff.multilaterate(st[1:2], rg[1:2], method=name, objective=obj, sigma=1e-9)
        mixed = roundoff.multilaterate(st, rg, method=name, objective=obj, sigma=sig)
        assert np.array_equal(mixed.upper[1], alone.upper[0]), name
        assert np.array_equal(mixed.status[1:2], alone.status)


def test_station_weights_are_exact_ratios_and_refuse_what_they_cannot_weigh():
    w, bad = station_weights(np.array([[1.0, 2.0, 4.0], [0.0, 1.0, 1.0], [0.0, 0.0, 0.0]]), "f8")
    assert w is not None
    assert w[0].tolist() == [1.0, 0.25, 0.0625]  # (σ_min/σᵢ)², exact here
    assert bad.tolist() == [False, True, False]  # a noiseless station beside noisy ones
    assert w[1].tolist() == [1.0, 1.0, 1.0] and w[2].tolist() == [1.0, 1.0, 1.0]
    # Ratios whose square leaves float32's normal range: refused, not weighed coarsely.
    w32, bad32 = station_weights(np.array([[1.0, 2.0**64], [1.0, 2.0**62]]), "f4")
    assert w32 is not None and bad32.tolist() == [True, False]
    assert w32[1, 1] == np.float32(2.0**-124)


def test_a_case_mixing_zero_and_positive_sigma_is_invalid_input_alone():
    st, rg = _cases(7, "float64", N=3)
    sig = np.tile(SIGMA, (3, 1))
    sig[1, 0] = 0.0
    for solve in (roundoff.multilaterate, truth.multilaterate):
        out = solve(st, rg, sigma=sig)
        status = np.asarray(out.status)
        assert status[1] & int(Status.INVALID_INPUT)
        assert not (status[[0, 2]] & int(Status.INVALID_INPUT)).any()
    sol = roundoff.multilaterate(st, rg, sigma=sig)
    assert np.isnan(sol.upper[1]).all() and np.isfinite(sol.upper[[0, 2]]).all()


@pytest.mark.parametrize("name", ["linear", "srls", "best_triple"])
def test_a_solver_that_does_not_weigh_refuses_unequal_sigma_naming_those_that_do(name):
    st, rg = _cases(9, "float64", N=2)
    with pytest.raises(ValueError, match=name) as info:
        roundoff.multilaterate(st, rg, method=name, sigma=SIGMA)
    assert all(m in str(info.value) for m in WEIGHING)
    roundoff.multilaterate(st, rg, method=name, sigma=0.01)  # equal σ: nothing to weigh
    with pytest.raises(ValueError, match="weights"):
        truth.multilaterate(st, rg, objective="linear", sigma=SIGMA)


@pytest.fixture(scope="module")
def unequal():
    return load_multi_families()["m_unequal_anchors"]


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_the_weighing_solvers_reach_the_weighted_truth_on_unequal_anchors(unequal, dtype):
    """Within a few u of the exact weighted minimizer (measured p99: compensated_newton
    1.0, newton 1.9, gauss_newton 3.8, eigen (squared) 150 in float64), and far from
    the unweighted one. As in the sweep, the solvers' answers (both branches) are starts
    for the range truth, whose side test then sees the other side's minimum too; cases
    either calls ambiguous are left out (the side tests are compared elsewhere)."""
    b = unequal.generate(dtype, 6, 0, count=24)
    sig = b.station_sigma
    u = np.finfo(dtype).eps / 2
    bounds = {"compensated_newton": 4, "newton": 8, "gauss_newton": 16, "eigen": 1000}
    for name, limit in bounds.items():
        obj = get_multi_method(name).objectives[0]
        got = roundoff.multilaterate(
            b.stations, b.ranges, method=name, objective=obj, dtype=dtype, sigma=sig
        )
        starts = np.stack([got.upper, got.lower], axis=1).astype(np.float64)
        ref = truth.multilaterate(
            b.stations, b.ranges, objective=obj, dtype=dtype, sigma=sig, starts=starts
        )
        keep = (np.asarray(ref.status) == 0) & (got.status == 0)
        want = ref.to_float64()[0][keep]
        assert got.upper.dtype == np.dtype(dtype)
        e_u = np.abs(got.upper[keep] - want).max(axis=1) / (u * np.abs(want).max(axis=1))
        assert keep.sum() >= 18 and np.percentile(e_u, 99) <= limit, (name, np.sort(e_u)[-3:])
        if obj == "range":  # the side test is the range objective's (squared: none)
            same = np.asarray(ref.status) == got.status
            assert same.mean() >= 0.9, (name, np.asarray(ref.status), got.status)
    plain = truth.multilaterate(b.stations, b.ranges, objective="range", dtype=dtype)
    far = np.abs(plain.to_float64()[0] - ref.to_float64()[0]).max(axis=1)
    assert np.median(far) > 1e3 * u * 10  # centimetres apart in a 10 m room


def test_weighing_is_efficient_where_not_weighing_is_not(unequal):
    """RMSE over the per-station CRB, √tr(Σ uᵢuᵢᵀ/σᵢ²)⁻¹, on 200 cases at n = 8 (measured
    0.999 weighted, 1.966 unweighted)."""
    b = unequal.generate("float64", 8, 0)
    bound = crb(b.stations, b.point, b.station_sigma)
    assert (bound < crb(b.stations, b.point, b.sigma * 5.0)).all()  # better than all-poor
    ratio = {}
    for label, sig in (("weighted", b.station_sigma), ("unweighted", None)):
        sol = roundoff.multilaterate(b.stations, b.ranges, sigma=sig)
        ok = sol.status == 0
        err = np.sqrt(((sol.upper - b.point) ** 2).sum(axis=1))
        ratio[label] = np.sqrt(np.mean(err[ok] ** 2) / np.mean(bound[ok] ** 2))
    assert ratio["weighted"] <= 1.10 < 1.5 <= ratio["unweighted"], ratio


def test_the_unequal_family_draws_each_anchors_noise_and_refuses_bad_factors(unequal):
    b = unequal.generate("float64", 6, 0, count=4000)
    assert b.anchor_noise is not None and b.anchor_noise.tolist() == [1, 1, 5, 1, 1, 5]
    resid = b.ranges - np.sqrt(((b.stations - b.point[:, None]) ** 2).sum(-1))
    spread = resid.std(axis=0) / b.sigma.mean()
    assert np.allclose(spread, b.anchor_noise, rtol=0.08), spread
    base = {k: getattr(unequal, k) for k in ("name", "generator", "noise", "instances", "seed")}
    base["stations"] = [4]
    for bad in ([1.0, -1.0], [1.0, 2000.0], "5"):
        with pytest.raises(FamilyError, match="anchor_noise"):
            parse_multi_family({**base, "anchor_noise": bad})
    alike = load_multi_families()["m_uwb_room"].generate("float64", 4, 0, count=3)
    assert alike.anchor_noise is None and alike.station_sigma.shape == (3, 4)


def test_the_lower_bound_weighs_the_stations_as_the_truth_does():
    """The weighted truth's minimum is confirmed global under the weighted objective; the
    unweighted minimizer, a point of higher weighted objective, is not, and the bound it
    leaves stays below the weighted minimum."""
    from roundoff.truth.bound import range_lower_bound

    st, rg = _cases(13, "float64", N=1)
    w = station_weights(SIGMA[None], np.float64)[0][0]
    good = truth.multilaterate(st, rg, objective="range", sigma=SIGMA * 1e-9).to_float64()[0][0]
    plain = truth.multilaterate(st, rg, objective="range").to_float64()[0][0]
    yes = range_lower_bound(st[0], rg[0], good, weights=w)
    no = range_lower_bound(st[0], rg[0], plain, weights=w)
    assert yes.confirmed and not no.confirmed
    assert no.lower <= yes.upper < no.upper
    # The unweighted bound at the unweighted point: confirmed there, as before.
    assert range_lower_bound(st[0], rg[0], plain).confirmed
    with pytest.raises(ValueError, match="weights"):
        range_lower_bound(st[0], rg[0], good, weights=w * 2)


def test_scipy_weighs_its_residuals_by_the_root_of_the_weights(unequal):
    b = unequal.generate("float64", 6, 0, count=8)
    sig = b.station_sigma
    weighted = truth.multilaterate(b.stations, b.ranges, objective="range", sigma=sig * 1e-9)
    plain = truth.multilaterate(b.stations, b.ranges, objective="range")
    got = roundoff.multilaterate(b.stations, b.ranges, method="scipy", sigma=sig * 1e-9)
    w, p = weighted.to_float64()[0], plain.to_float64()[0]
    apart = np.abs(w - p).max(axis=1)
    assert (np.abs(got.upper - w).max(axis=1) < 1e-3 * apart).all()


ROOM6 = "0.5,0.5,2.7,9.5,0.5,0.3,9.5,7.5,2.7,0.5,7.5,0.3,5,0.2,1.5,5,7.8,2.2"


def test_recommend_with_anchor_sigma_ranks_the_weighing_solvers_only(capsys):
    from roundoff.cli import main

    argv = ["recommend", "--stations", ROOM6, "--anchor-sigma", "0.01,0.01,0.05,0.01,0.01,0.05",
            "--samples", "40"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "sigma per station [0.01, 0.01, 0.05, 0.01, 0.01, 0.05]" in out
    rows = [line.split() for line in out.splitlines()]
    ranked = {r[1] for r in rows if len(r) > 2 and r[0].isdigit() and r[1] != "points,"}
    assert ranked and ranked <= set(WEIGHING) and "compensated_newton" in ranked
    for extra, says in (
        (["--anchor-sigma", "0.01,0.02"], "--anchor-sigma needs 6"),
        (["--anchor-sigma", "0.01,0.01,0,0.01,0.01,0.01"], "> 0"),
    ):
        assert main(["recommend", "--stations", ROOM6, *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], err
    three = "0,0,0,4,0,0,0,4,0"
    assert main(["recommend", "--stations", three, "--anchor-sigma", "1,1,1"]) == 2
    assert "more than three stations" in capsys.readouterr().err


@pytest.mark.parametrize("thin", [1e-9, 1e-6])
def test_the_weighted_flat_valley_truth_is_the_truth_of_the_stations_counted(thin):
    """Nearly collinear stations (a flat ring valley: the cylindrical route certifies
    them): with integer weights the weighted truth still equals the truth of station i
    taken Wᵢ times, to the last bit, and answers every case."""
    import dataclasses

    fam = dataclasses.replace(
        load_multi_families()["m_near_collinear"], seed=777, stations=(5,), values=(thin,)
    )
    b = fam.generate("float64", 5, 0, count=4)
    weighted = truth.multilaterate(b.stations, b.ranges, objective="range", sigma=SIGMA * 1e-9)
    rst, rrg = _replicated(b.stations, b.ranges.astype(np.float64))
    counted = truth.multilaterate(rst, rrg, objective="range")
    assert (np.asarray(weighted.status) == 0).all(), weighted.status
    assert (np.asarray(counted.status) == 0).all()
    (wh, wl), _ = weighted.to_float64_pair()
    (ch, cl), _ = counted.to_float64_pair()
    assert np.array_equal(wh, ch) and np.array_equal(wl, cl)


@pytest.mark.parametrize("name", WEIGHING)
def test_float64_weights_do_not_promote_a_float32_solve(name):
    """Each weighing solver called directly on float32 data with float64 weights answers
    in float32 (its arithmetic stays there)."""
    m = get_multi_method(name)
    if "float32" not in m.compute_dtypes:
        pytest.skip(f"{name} computes in float64 only")
    st, rg = _cases(21, "float32", N=3)
    w = station_weights(np.tile(SIGMA, (3, 1)), np.float64)[0]
    out = m.solve(st.astype(np.float32), rg.astype(np.float32), m.objectives[0], weights=w)
    assert out.upper.dtype == np.float32 and out.lower.dtype == np.float32
