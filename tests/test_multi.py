"""More than three stations: the exact least-squares truth, the solvers, the rules."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

import roundoff
from roundoff import Status
from roundoff.analysis import multi as am
from roundoff.cases.files import FamilyError
from roundoff.cases.multistation import load_multi_families, parse_multi_family
from roundoff.core.status import NO_ANSWER
from roundoff.metrics.multistation import crb, judge_multi
from roundoff.multi import get_multi_method, multi_method_names
from roundoff.truth import multilaterate as exact

COPLANAR = int(Status.COPLANAR_STATIONS)
DEGENERATE = int(Status.DEGENERATE_STATIONS)


def random_cases(seed: int, N: int, n: int, noise: float, offset: float = 0.0):
    rng = np.random.default_rng(seed)
    st = rng.uniform(0, 10, (N, n, 3)) + offset
    p = rng.uniform(0, 10, (N, 3)) + offset
    rg = np.abs(np.linalg.norm(st - p[:, None], axis=2) + rng.normal(0, noise, (N, n)))
    return st, rg, p


def _mp(x):
    return [mpmath.mpf(float(c)) for c in x]


def _squared_grad_hess(X, st, rg):
    g = [mpmath.mpf(0)] * 3
    H = mpmath.zeros(3, 3)
    for a, r in zip(st, rg, strict=True):
        d = [X[j] - mpmath.mpf(float(a[j])) for j in range(3)]
        res = sum(c * c for c in d) - mpmath.mpf(float(r)) ** 2
        for j in range(3):
            g[j] += 4 * res * d[j]
            for k in range(3):
                H[j, k] += 8 * d[j] * d[k] + (4 * res if j == k else 0)
    return g, H


def _squared_objective(x, st, rg):
    return float(np.sum((np.sum((x - st) ** 2, axis=1) - rg**2) ** 2))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_squared_truth_is_the_global_minimizer_by_an_independent_search(seed):
    # Independent: multistart in float64 (scipy) finds every basin; mpmath Newton at 60
    # digits polishes the best; the integer truth must agree to far below float64.
    from scipy.optimize import minimize

    st, rg, _ = random_cases(seed, 4, 5, 0.5)
    tr = exact(st, rg, objective="squared")
    rng = np.random.default_rng(seed)
    for i in range(4):
        runs = [
            minimize(_squared_objective, x0, args=(st[i], rg[i]), method="BFGS")
            for x0 in rng.uniform(-10, 20, (24, 3))
        ]
        best = min(runs, key=lambda r: r.fun)
        with mpmath.workdps(60):
            X = _mp(best.x)
            for _ in range(12):
                g, H = _squared_grad_hess(X, st[i], rg[i])
                step = mpmath.lu_solve(H, mpmath.matrix(g))
                X = [X[j] - step[j] for j in range(3)]
            got = tr.upper[i]
            err = max(abs(got[j] - X[j]) for j in range(3))
        assert tr.status[i] == 0
        assert float(err) < 1e-40 * 10
        truth_value = _squared_objective(np.array([float(c) for c in got]), st[i], rg[i])
        assert truth_value <= min(r.fun for r in runs) * (1 + 1e-12) + 1e-12


def test_range_truth_is_stationary_and_no_start_finds_lower():
    from scipy.optimize import least_squares

    st, rg, _ = random_cases(4, 6, 6, 0.3)
    tr = exact(st, rg, objective="range")
    up, _ = tr.to_float64()
    rng = np.random.default_rng(0)
    for i in range(6):
        assert tr.status[i] == 0
        with mpmath.workdps(60):
            X = tr.upper[i]
            g = [mpmath.mpf(0)] * 3
            for a, r in zip(st[i], rg[i], strict=True):
                d = [X[j] - mpmath.mpf(float(a[j])) for j in range(3)]
                dist = mpmath.sqrt(sum(c * c for c in d))
                for j in range(3):
                    g[j] += (dist - mpmath.mpf(float(r))) * d[j] / dist
            assert max(abs(c) for c in g) < mpmath.mpf(10) ** -40

        def f(x, i=i):
            return np.linalg.norm(x - st[i], axis=1) - rg[i]

        best = min(
            (least_squares(f, x0).cost for x0 in rng.uniform(-10, 20, (16, 3))), default=np.inf
        )
        assert 0.5 * np.sum(f(up[i]) ** 2) <= best * (1 + 1e-9) + 1e-15


@pytest.mark.parametrize("objective", ["linear", "linear_centred"])
def test_linear_truths_match_mpmath_least_squares(objective):
    st, rg, _ = random_cases(5, 3, 7, 0.2, offset=1e4)
    tr = exact(st, rg, objective=objective)
    for i in range(3):
        with mpmath.workdps(80):
            a = [_mp(s) for s in st[i]]
            r = [mpmath.mpf(float(v)) for v in rg[i]]
            if objective == "linear":
                ref, rr = a[0], r[0]
                rows = [[2 * (a[k][j] - ref[j]) for j in range(3)] for k in range(1, 7)]
                rhs = [
                    sum(c * c for c in a[k]) - sum(c * c for c in ref) - r[k] ** 2 + rr**2
                    for k in range(1, 7)
                ]
            else:
                c = [sum(a[k][j] for k in range(7)) / 7 for j in range(3)]
                b = [r[k] ** 2 - sum((a[k][j] - c[j]) ** 2 for j in range(3)) for k in range(7)]
                bm = sum(b) / 7
                rows = [[-2 * (a[k][j] - c[j]) for j in range(3)] for k in range(7)]
                rhs = [b[k] - bm for k in range(7)]
            A = mpmath.matrix(rows)
            x = mpmath.lu_solve(A.T * A, A.T * mpmath.matrix(rhs))
            if objective == "linear_centred":
                x = [x[j] + c[j] for j in range(3)]
            err = max(abs(tr.upper[i][j] - x[j]) for j in range(3))
        assert float(err) < 1e-40 * 1e4


def _coplanar_cases(N=8, n=6, seed=6):
    rng = np.random.default_rng(seed)
    st = rng.uniform(0, 10, (N, n, 3))
    st[:, :, 2] = 2.5
    p = np.c_[rng.uniform(0, 10, (N, 2)), rng.uniform(0.5, 2.0, N)]
    rg = np.linalg.norm(st - p[:, None], axis=2) + rng.normal(0, 0.01, (N, n))
    return st, np.abs(rg), p


@pytest.mark.parametrize("objective", ["squared", "range"])
def test_coplanar_truth_gives_both_mirror_minimizers(objective):
    st, rg, _ = _coplanar_cases()
    tr = exact(st, rg, objective=objective)
    up, lo = tr.to_float64()
    assert (tr.status == COPLANAR).all()
    # Mirror images in the plane z = 2.5, upper on the side ν = (a2 - a1) x (a3 - a1).
    assert np.allclose(up[:, :2], lo[:, :2], rtol=0, atol=1e-12)
    assert np.allclose(up[:, 2] - 2.5, 2.5 - lo[:, 2], rtol=0, atol=1e-12)
    nu = np.cross(st[:, 1] - st[:, 0], st[:, 2] - st[:, 0])
    assert (((up - st[:, 0]) * nu).sum(axis=1) >= 0).all()


def test_collinear_and_bad_rows_do_not_touch_the_rest_of_the_batch():
    st, rg, _ = random_cases(7, 6, 5, 0.1)
    st[1] = np.linspace([0, 0, 0], [4, 4, 4], 5)  # collinear
    rg[2, 3] = np.nan
    rg[3, 0] = -1.0
    st[4, 2, 1] = np.inf
    alone = {
        m: roundoff.multilaterate(st[[0, 5]], rg[[0, 5]], method=m)
        for m in ("eigen", "newton", "linear_centred")
    }
    for m in multi_method_names():
        sol = roundoff.multilaterate(st, rg, method=m)
        for k in (2, 3, 4):
            assert sol.status[k] == int(Status.INVALID_INPUT), (m, k)
            assert np.isnan(sol.upper[k]).all()
        assert sol.status[1] & (DEGENERATE | int(Status.NOT_CONVERGED)) or m == "scipy", m
        assert np.isfinite(sol.upper[[0, 5]]).all(), m
        if m in alone:
            assert np.array_equal(sol.upper[[0, 5]], alone[m].upper)
    tr = exact(st, rg)
    assert tr.status[1] == DEGENERATE and tr.status[2] == int(Status.INVALID_INPUT)


def test_solver_statuses_on_coplanar_stations():
    st, rg, _ = _coplanar_cases()
    tr = exact(st, rg, objective="squared")
    tu, tl = tr.to_float64()
    for m in ("eigen", "gauss_newton", "newton", "best_triple"):
        sol = roundoff.multilaterate(st, rg, method=m)
        assert (sol.status & COPLANAR).all(), m
        # Both mirror answers, each on its side.
        assert (np.sign(sol.upper[:, 2] - 2.5) == -np.sign(sol.lower[:, 2] - 2.5)).all(), m
    e = roundoff.multilaterate(st, rg, method="eigen")
    assert np.abs(e.upper - tu).max() < 1e-9 and np.abs(e.lower - tl).max() < 1e-9
    for m in ("linear", "linear_centred", "srls"):
        sol = roundoff.multilaterate(st, rg, method=m)
        assert (sol.status & DEGENERATE).all() and np.isnan(sol.upper).all(), m
    # The peer baseline finds one point; the flag and its mirror are added, as the others'.
    sc = roundoff.multilaterate(st[:3], rg[:3], method="scipy")
    assert (sc.status & COPLANAR).all()
    assert np.allclose(sc.upper[:, 2] - 2.5, 2.5 - sc.lower[:, 2], rtol=0, atol=1e-9)


def test_inconsistent_ranges_never_fail_the_batch():
    rng = np.random.default_rng(8)
    st = rng.uniform(0, 10, (20, 6, 3))
    rg = rng.uniform(0, 30, (20, 6))  # ranges of no point at all
    rg[0] = 0.0
    for m in multi_method_names():
        sol = roundoff.multilaterate(st, rg, method=m)
        assert sol.upper.shape == (20, 3), m
        ok = sol.status == 0
        assert np.isfinite(sol.upper[ok]).all(), m


@pytest.mark.parametrize(
    "method", ["linear", "linear_centred", "srls", "eigen", "gauss_newton", "newton", "best_triple"]
)
def test_float32_runs_in_float32_and_differs_from_float64(method):
    st, rg, _ = random_cases(9, 50, 6, 0.05)
    s32 = roundoff.multilaterate(st, rg, method=method, dtype="float32")
    s64 = roundoff.multilaterate(st.astype(np.float32), rg.astype(np.float32), method=method)
    mixed = roundoff.multilaterate(st, rg, method=method, dtype="float32", compute_dtype="float64")
    assert s32.upper.dtype == np.float32 and s64.upper.dtype == np.float64
    assert mixed.upper.dtype == np.float32 and mixed.precision == "mixed"
    ok = (s32.status == 0) & (s64.status == 0)
    d = np.abs(s32.upper[ok].astype(np.float64) - s64.upper[ok])
    assert d.max() > 0  # really computed in float32
    assert np.median(d) < 1e-3


@pytest.mark.parametrize(
    ("method", "bound"), [("eigen", 1e3), ("newton", 100.0), ("linear_centred", 1e3)]
)
def test_stable_solvers_stay_near_their_exact_minimizer(method, bound):
    st, rg, _ = random_cases(10, 300, 6, 0.05)
    sol = roundoff.multilaterate(st, rg, method=method)
    tr = exact(st, rg, objective=sol.objective)
    r = judge_multi(sol.upper, sol.lower, sol.status, tr.to_float64_pair(), tr.status, st, 53)
    assert np.quantile(r["e_u"], 0.99) < bound


def test_far_offset_ruins_the_linearization_unless_centred():
    st, rg, _ = random_cases(11, 200, 6, 0.01, offset=1e6)
    out = {}
    for m in ("linear", "linear_centred"):
        sol = roundoff.multilaterate(st, rg, method=m)
        tr = exact(st, rg, objective=sol.objective)
        r = judge_multi(sol.upper, sol.lower, sol.status, tr.to_float64_pair(), tr.status, st, 53)
        out[m] = np.quantile(r["e_u"], 0.99)
    assert out["linear"] > 1e5 and out["linear_centred"] < 100


def test_judging_rules_on_cases_that_go_wrong():
    st, rg, _ = random_cases(12, 4, 5, 0.0)
    tr = exact(st, rg)
    up, lo = tr.to_float64()
    sol_up, sol_lo = up.copy(), lo.copy()
    status = np.zeros(4, dtype=np.uint8)
    sol_up[1] = np.nan  # no answer: total loss
    status[2] = int(Status.NOT_CONVERGED)  # a flag the exact problem has not: total loss
    r = judge_multi(sol_up, sol_lo, status, tr.to_float64_pair(), tr.status, st, 53)
    assert np.isfinite(r["e_u"][[0, 3]]).all() and (r["e_u"][[0, 3]] < 1).all()
    assert np.isinf(r["e_u"][[1, 2]]).all() and (r["bits_lost"][[1, 2]] == 53).all()
    # Truth with no answer (collinear): judged by status alone.
    st2 = st.copy()
    st2[0] = np.linspace([0, 0, 0], [1, 2, 3], 5)
    tr2 = exact(st2, rg)
    r2 = judge_multi(up, lo, np.zeros(4, np.uint8), tr2.to_float64_pair(), tr2.status, st2, 53)
    assert np.isnan(r2["e_u"][0]) and not r2["status_ok"][0]
    # Mirror pairs are matched in either order.
    cst, crg, _ = _coplanar_cases(3)
    ctr = exact(cst, crg)
    cu, cl = ctr.to_float64()
    flags = np.full(3, COPLANAR, np.uint8)
    a = judge_multi(cu, cl, flags, ctr.to_float64_pair(), ctr.status, cst, 53)["e_u"]
    b = judge_multi(cl, cu, flags, ctr.to_float64_pair(), ctr.status, cst, 53)["e_u"]
    assert np.array_equal(a, b) and (a < 1).all()
    # One branch for two minimizers is a wrong answer, not a pass.
    c = judge_multi(cu, cu, flags, ctr.to_float64_pair(), ctr.status, cst, 53)["e_u"]
    assert (c > 1e10).all()


def test_crb_is_linear_in_sigma_and_matches_the_fisher_information():
    st, _, p = random_cases(13, 5, 6, 0.0)
    c1 = crb(st, p, np.ones(5))
    assert np.allclose(crb(st, p, np.full(5, 0.3)), 0.3 * c1)
    u = (p[:, None] - st) / np.linalg.norm(p[:, None] - st, axis=2, keepdims=True)
    for i in range(5):
        J = u[i].T @ u[i]
        assert np.isclose(c1[i], np.sqrt(np.trace(np.linalg.inv(J))))


def test_crb_with_per_anchor_sigma_is_the_weighted_fisher_information():
    """Issue 25, per-anchor weights: J = Σ uᵢuᵢᵀ/σᵢ², checked against J inverted in
    mpmath (50 digits), equal σᵢ against the per-case form, a station of huge σ against
    the set without it, and a noiseless or unknown σᵢ flagged NaN, not a number."""
    import mpmath

    st, _, p = random_cases(17, 5, 6, 0.0)
    rng = np.random.default_rng(25)
    sig = rng.uniform(0.05, 2.0, size=(5, 6))  # unequal anchors
    got = crb(st, p, sig)
    u = (p[:, None] - st) / np.linalg.norm(p[:, None] - st, axis=2, keepdims=True)
    with mpmath.workdps(50):
        for i in range(5):
            J = mpmath.matrix(3, 3)
            for k in range(6):
                for a in range(3):
                    for b in range(3):
                        J[a, b] += mpmath.mpf(u[i, k, a]) * u[i, k, b] / mpmath.mpf(sig[i, k]) ** 2
            want = mpmath.sqrt(sum((J**-1)[a, a] for a in range(3)))
            assert abs(got[i] - float(want)) <= 1e-12 * float(want)
    # Equal σᵢ: the per-case bound (the report's, bit for bit unchanged) to rounding.
    np.testing.assert_allclose(
        crb(st, p, np.full((5, 6), 0.3)), crb(st, p, np.full(5, 0.3)), rtol=1e-14
    )
    # A station of huge σ carries no information: the bound of the others alone.
    far = sig.copy()
    far[:, 2] = 1e150
    keep = [0, 1, 3, 4, 5]
    np.testing.assert_allclose(crb(st, p, far), crb(st[:, keep], p, sig[:, keep]), rtol=1e-12)
    # A noisier station never lowers the bound.
    worse = sig.copy()
    worse[:, 0] *= 3
    assert (crb(st, p, worse) >= got).all()
    bad = sig.copy()
    bad[0, 1], bad[1, 4], bad[2, 0] = 0.0, np.nan, np.inf
    out = crb(st, p, bad)
    assert np.isnan(out[:3]).all() and np.isfinite(out[3:]).all()


def _cols(rows):
    keys = rows[0].keys()
    return {k: np.array([r[k] for r in rows]) for k in keys}


def _cell(method, objective, n, value, ratio, bits=1.0, family="m_noise"):
    """100 judged float64 rows of one solver at one (n, σ_r): every case answered with
    ``bits`` bits lost and an error ``ratio`` times its Cramér–Rao bound (0.1)."""
    return [
        {
            "family": family,
            "precision": "float64",
            "method": method,
            "objective": objective,
            "e_u": 2.0**bits,
            "bits_lost": bits,
            "answered": True,
            "status_ok": True,
            "n": n,
            "value": value,
            "err_true": ratio * 0.1,
            "crb": 0.1,
            "case": k,
        }
        for k in range(100)
    ]


def test_the_rule_recommends_sound_and_efficient_of_the_lowest_cost_class():
    rows = []
    for m, bits, ratio in (("eigen", 3.0, 1.05), ("newton", 1.0, 1.0), ("linear", 30.0, 1.5)):
        for fam, value in (("m_uwb_room", 0.0), ("m_noise", 0.001)):
            for k in range(100):
                rows.append(
                    {
                        "family": fam,
                        "precision": "float64",
                        "method": m,
                        "objective": {"eigen": "squared", "newton": "range", "linear": "linear"}[m],
                        "e_u": 2.0**bits,
                        "bits_lost": bits,
                        "answered": True,
                        "status_ok": True,
                        "n": 6,
                        "value": value,
                        "err_true": ratio * 0.1,
                        "crb": 0.1,
                        "case": k,
                    }
                )
    cols = _cols(rows)
    adv = am.advise(cols)[0]
    # linear: 30 bits, above half the bits and above the best (1 bit) + 2: not sound.
    assert adv.scores[0].method == "eigen"  # closed form beats iterative
    assert {s.method: s.sound for s in adv.scores}["linear"] is False
    assert "use eigen" in adv.sentence()


def test_a_solver_measured_on_a_subsample_is_never_called_efficient():
    """Rule 2: an RMSE over a subsample of the cases proves nothing: scipy (per_row) at
    the bound itself is not efficient, and newton, 1.05 × the bound, is."""
    rows = []
    for m, ratio in (("scipy", 1.0), ("newton", 1.05)):
        rows += _cell(m, "range", 6, 0.001, ratio)
    adv = am.advise(_cols(rows))[0]
    eff = {s.method: s.efficient for s in adv.scores}
    assert eff == {"scipy": False, "newton": True}
    assert adv.scores[0].method == "newton"


def test_an_inefficient_verdict_names_the_cell_its_ratio_and_the_limit():
    """linear is inefficient at n = 6 only (its ratio 1.30 against the limit 1.10 × 1.00
    there): the verdict names that cell, not the n = 8 one where it is fine; a ratio just
    above its limit is printed with the digits that show it."""
    rows = []
    for m, ratios in (("newton", {6: 1.0, 8: 1.0}), ("linear", {6: 1.3, 8: 1.05})):
        for n, ratio in ratios.items():
            rows += _cell(m, {"newton": "range", "linear": "linear"}[m], n, 0.001, ratio)
    adv = am.advise(_cols(rows))[0]
    lin = next(s for s in adv.scores if s.method == "linear")
    assert not lin.efficient
    assert lin.inefficient == "RMSE/CRB 1.300 > 1.100 at n = 6, σ_r = 0.1%"
    assert next(s for s in adv.scores if s.method == "newton").inefficient == ""
    assert (
        am._inefficient(
            [{"n": 6, "noise": 0.001, "ratio": 1.10001, "answered": 1.0}], {(6, 0.001): 1.0}, False
        )
        == "RMSE/CRB 1.10001 > 1.10000 at n = 6, σ_r = 0.1%"
    )
    # The ranking prints that reason, and its p99s come from 200 cases: marked so.
    from roundoff.report.sections import multistation as section

    table = section._ranking(adv)
    row = next(r for r in table.rows if r[1] == "linear")
    assert row[6] == "no: " + lin.inefficient
    assert row[4] == "1.0 (m_noise) (n = 200)"
    acc = am.accuracy(_cols(rows))
    cell = section._accuracy_table(acc, "float64", ["newton"]).rows[0][1]
    assert cell.endswith("(n = 200)")


def test_multi_families_load_and_are_reproducible():
    fams = load_multi_families()
    assert {
        "m_uwb_room",
        "m_near_coplanar",
        "m_far_offset",
        "m_gnss",
        "m_near_collinear",
        "m_noise",
    } <= set(fams)
    assert min(min(f.stations) for f in fams.values()) == 4
    assert max(max(f.stations) for f in fams.values()) == 12
    a = fams["m_gnss"].generate("float32", 8, 0, 5)
    b = fams["m_gnss"].generate("float32", 8, 0, 5)
    assert np.array_equal(a.ranges, b.ranges) and a.ranges.dtype == np.float32
    assert np.allclose(np.linalg.norm(a.stations, axis=2), 2.656e7, rtol=1e-6)
    with pytest.raises(FamilyError, match="stations"):
        parse_multi_family(
            {"name": "x", "generator": "room", "stations": [2], "instances": 1, "seed": 1}
        )


def test_bad_arguments_are_refused_by_name():
    st, rg, _ = random_cases(14, 2, 5, 0.0)
    with pytest.raises(ValueError, match="ranges"):
        roundoff.multilaterate(st, rg[:, :4])
    with pytest.raises(ValueError, match="stations"):
        roundoff.multilaterate(st[:, :2], rg[:, :2])
    with pytest.raises(ValueError, match="objective"):
        roundoff.multilaterate(st, rg, method="eigen", objective="range")
    with pytest.raises(ValueError, match="computes in"):
        roundoff.multilaterate(st, rg, method="scipy", dtype="float32")
    with pytest.raises(ValueError, match="unknown multi-station method"):
        roundoff.multilaterate(st, rg, method="nope")
    with pytest.raises(TypeError, match="stations"):
        roundoff.multilaterate(st.astype(str), rg)
    with pytest.raises(ValueError, match="objective"):
        exact(st, rg, objective="nope")


def test_registry_objectives_have_exact_references():
    for m in multi_method_names():
        for obj in get_multi_method(m).objectives:
            assert obj in roundoff.truth.OBJECTIVES or obj == "triple"


def test_recommend_with_more_than_three_stations(capsys):
    from roundoff.cli import main

    stations = "0,0,2.8,10,0,2.5,10,8,2.9,0,8,2.6,5,4,0.3"
    assert main(["recommend", "--stations", stations, "--sigma", "0.05", "--samples", "60"]) == 0
    out = capsys.readouterr().out
    assert "5 stations" in out and "advice: float64:" in out
    for m in multi_method_names():
        assert m in out
    assert main(["recommend", "--stations", stations, "--samples", "40"]) == 0
    assert "efficiency not judged: no noisy cases" in capsys.readouterr().out
    assert main(["recommend", "--stations", "0,0,0,1,0,0,0,1,0,1"]) == 2
    assert "3 numbers per station" in capsys.readouterr().err


def test_multi_sweep_resumes_and_feeds_the_report_section(tmp_path):
    from roundoff import report
    from roundoff.analysis.multi import as_columns
    from roundoff.harness.multi import run_multi
    from roundoff.report.context import Context
    from roundoff.report.sections import multistation

    fams = load_multi_families()
    chosen = [fams["m_noise"], fams["m_far_offset"]]
    first = run_multi(chosen, tmp_path, instances=4, precisions=["float64"])
    files = sorted(p.name for p in tmp_path.glob("*.parquet"))
    again = run_multi(chosen, tmp_path, instances=4, precisions=["float64"])
    assert files == sorted(p.name for p in tmp_path.glob("*.parquet"))
    for name in first.column_names:
        a, b = first.column(name).to_numpy(), again.column(name).to_numpy()
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
    cols = as_columns(first)
    assert set(cols["method"]) == set(multi_method_names())
    ctx = Context({"method": np.array([])}, {}, figures=False, multi=cols)
    sections = multistation.build(ctx)
    assert sections[0].title.startswith("More than three stations")
    html = report.to_html(sections)
    assert "RMSE / Cramér–Rao bound" in html and "m_far_offset" in html


def test_default_solver_is_the_one_the_committed_report_names():
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "reports" / "README.md").read_text()
    section = text.split("## More than three stations", 1)[1]
    line = next(t for t in section.splitlines() if t.startswith("**float64: "))
    # "use X — ..." or "no solver met the rule; X comes closest: ..."
    named = line.split("; ", 1)[1] if "no solver met" in line else line.split("use ", 1)[1]
    assert named.split()[0] == roundoff.DEFAULT_MULTI_METHOD


def test_local_minima_are_certified_and_never_lower_than_the_global_truth():
    from roundoff.truth import nearest_local_minimum

    b = load_multi_families()["m_noise"].generate("float64", 6, 2, 300)
    tr = exact(b.stations, b.ranges, objective="range")
    up, _ = tr.to_float64()
    c = b.stations.mean(axis=1)
    normal = np.linalg.svd(b.stations - c[:, None])[2][:, -1]
    mirror = up - 2 * ((up - c) * normal).sum(axis=1)[:, None] * normal
    (hi, _), found = nearest_local_minimum(b.stations, b.ranges, mirror)
    (same, _), found_same = nearest_local_minimum(b.stations, b.ranges, up)
    assert found_same.all() and np.abs(same - up).max() < 1e-12 * 10

    def cost(x, rows):
        d = np.linalg.norm(x[:, None] - b.stations[rows], axis=2) - b.ranges[rows]
        return (d**2).sum(axis=1)

    other = np.flatnonzero(found & (np.linalg.norm(hi - up, axis=1) > 1e-3))
    assert other.size >= 1  # this geometry has second minima
    assert (cost(hi[other], other) >= cost(up[other], other) - 1e-15).all()


@settings(max_examples=40, deadline=None)
@given(
    seed=hs.integers(0, 2**32 - 1),
    n=hs.integers(3, 9),
    scale=hs.sampled_from([1e-3, 1.0, 1e3, 1e6]),
    flat=hs.sampled_from([1.0, 1e-6, 0.0]),
    dup=hs.booleans(),
)
def test_truth_is_never_beaten_and_no_solver_raises(seed, n, scale, flat, dup):
    rng = np.random.default_rng(seed)
    st = rng.uniform(-1, 1, (4, n, 3)) * scale
    st[..., 2] *= flat  # coplanar (0), nearly (1e-6) or not
    if dup:
        st[:, 1] = st[:, 0]  # a coincident pair
    rg = np.abs(rng.uniform(0, 2, (4, n)) * scale)
    tr = exact(st, rg, objective="squared")
    tu, _ = tr.to_float64()

    def cost(x, rows):
        return ((((x[:, None] - st[rows]) ** 2).sum(axis=2) - rg[rows] ** 2) ** 2).sum(axis=1)

    for m in multi_method_names():
        if m == "scipy":
            continue
        sol = roundoff.multilaterate(st, rg, method=m)
        assert sol.upper.shape == (4, 3) and sol.upper.dtype == np.float64
        ok = (sol.status & int(NO_ANSWER)) == 0
        ok &= (tr.status & int(NO_ANSWER)) == 0
        ok &= np.isfinite(sol.upper).all(axis=1)
        # The exact global minimum is never above any solver's point (float rounding aside).
        c_t, c_s = cost(tu[ok], ok), cost(sol.upper[ok].astype(np.float64), ok)
        assert (c_t <= c_s * (1 + 1e-9) + 1e-12 * scale**4 * n).all(), m


def test_three_stations_agree_with_trilateration():
    # Three stations are always coplanar: the SR-LS minimizers of consistent ranges are
    # the trilateration's two branches, and the exact truths agree too.
    st, rg, _ = random_cases(15, 50, 3, 0.0)
    tri = roundoff.trilaterate(st, rg, method="compensated")
    eig = roundoff.multilaterate(st, rg, method="eigen")
    assert (eig.status == COPLANAR).all() and (tri.status == 0).all()
    assert np.allclose(eig.upper, tri.upper, atol=1e-7) and np.allclose(
        eig.lower, tri.lower, atol=1e-7
    )
    t3 = roundoff.truth.solve(st, rg)
    tm = exact(st, rg)
    (a, _), (b, _) = t3.to_float64_pair()
    (c, _), (d, _) = tm.to_float64_pair()
    assert np.allclose(a, c, rtol=0, atol=1e-12) and np.allclose(b, d, rtol=0, atol=1e-12)


def test_float32_truth_is_the_truth_of_the_float32_inputs():
    st, rg, _ = random_cases(16, 20, 6, 0.1)
    a = exact(st, rg, objective="squared", dtype="float32")
    b = exact(st.astype(np.float32).astype(np.float64), rg.astype(np.float32), objective="squared")
    assert np.array_equal(a.to_float64()[0], b.to_float64()[0])
    assert a.rounded()[0].dtype == np.float32


def test_the_below_one_sentence_counts_cells_cases_and_uneven_bounds():
    from roundoff.analysis.multi import NOISE_FAMILY
    from roundoff.report.sections.multistation import _below_one

    n_cases = 200
    crb = np.ones(n_cases)
    crb[:2] = 7.0  # the largest 1% (2 cases) carry 98 / (98 + 198) = 33% of Σ CRB²
    err = np.ones(n_cases)
    err[-50:] = np.inf  # 150 answered
    cols = {
        "family": np.array([NOISE_FAMILY] * n_cases),
        "value": np.full(n_cases, 0.01),
        "n": np.full(n_cases, 4),
        "precision": np.array(["float64"] * n_cases),
        "method": np.array(["srls"] * n_cases),
        "crb": crb,
        "err_true": err,
    }
    eff = [
        {"noise": 0.01, "ratio": 0.5},
        {"noise": 0.01, "ratio": 2.0},
        {"noise": 0.0, "ratio": 0.1},  # noise-free cells have no bound: not counted
    ]
    text = _below_one(eff, cols)
    assert text.startswith("1 of 2 cells read below 1.")
    assert "150–150 answered cases" in text and "= 6–6%" in text  # 1/√300
    assert "carry 33–33% of Σ CRB²" in text


def test_truth_coverage_counts_each_case_once_and_names_why_it_has_no_answer():
    statuses = [0, 0, 128, int(Status.NOT_CONVERGED), int(Status.DEGENERATE_STATIONS), 4]
    rows = []
    for prec in ("float32", "mixed", "float64"):
        for m, obj in (("newton", "range"), ("gauss_newton", "range"), ("eigen", "squared")):
            for k, ts in enumerate(statuses):
                rows.append(
                    {
                        "family": "m_x",
                        "precision": prec,
                        "method": m,
                        "objective": obj,
                        "e_u": 1.0,
                        "bits_lost": 0.0,
                        "answered": True,
                        "status_ok": True,
                        "n": 6,
                        "value": 0.0,
                        "err_true": 0.1,
                        "crb": 0.1,
                        "case": k,
                        "truth_status": ts,
                    }
                )
    rows.append({**rows[0], "method": "best_triple", "objective": "triple", "truth_status": 32})
    got = {(c["data"], c["objective"]): c for c in am.truth_coverage(_cols(rows))}
    assert set(got) == {(d, o) for d in ("float32", "float64") for o in ("range", "squared")}
    for c in got.values():
        # Six distinct cases, whatever the number of solvers and precisions that ran them.
        assert (c["cases"], c["answered"], c["not_converged"], c["no_unique"], c["other"]) == (
            6,
            3,
            1,
            1,
            1,
        )


def test_efficiency_counts_noise_levels_up_to_max_noise_only():
    """Rule 2 counts 0 < σ_r ≤ MAX_NOISE (1%): linear, 1.5 × the bound at one level and at
    the bound at σ_r = 0.1%, is inefficient when that level is 1% (inside) and efficient
    when it is 1.5% (outside); the noise-free level never counts either."""
    assert am.MAX_NOISE == 0.01

    def rows_with(level):
        rows = []
        for m, ratios in (("newton", (1.0, 1.0, 1.0)), ("linear", (1.0, 1.5, 3.0))):
            for value, ratio in zip((0.001, level, 0.0), ratios, strict=True):
                rows += _cell(m, {"newton": "range", "linear": "linear"}[m], 6, value, ratio)
        return _cols(rows)

    def linear(level):
        adv = am.advise(rows_with(level))[0]
        return next(s for s in adv.scores if s.method == "linear")

    assert not linear(0.01).efficient
    assert linear(0.01).inefficient == "RMSE/CRB 1.500 > 1.100 at n = 6, σ_r = 1%"
    assert linear(0.015).efficient and linear(0.015).worst_ratio == pytest.approx(1.0)


def test_solvers_equal_on_every_criterion_are_a_tie_whatever_their_order():
    """Rule 3: newton and gauss_newton (one cost class), equal in p99 bits and RMSE/CRB,
    are both named, as a tie, whichever comes first in the table."""

    def rows(order):
        return _cols([r for m in order for r in _cell(m, "range", 6, 0.001, 1.0)])

    for order in (("newton", "gauss_newton"), ("gauss_newton", "newton")):
        adv = am.advise(rows(order))[0]
        assert adv.tied == ["gauss_newton", "newton"]
        assert "use gauss_newton and newton (a tie: equal on every criterion)" in adv.sentence()
