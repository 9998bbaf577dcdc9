"""``compensated_newton``: the compiled range solver against the exact truth — flat
valleys about nearly collinear stations, nearly coplanar float32 sets, every family and
precision — its routes and their thresholds, its statuses, its dtypes and its scale."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import roundoff
from roundoff import truth
from roundoff.cases.multistation import load_multi_families
from roundoff.core.status import Status
from roundoff.metrics.multistation import judge_multi

NAME = "compensated_newton"
AMB = int(Status.AMBIGUOUS_SIDE)
BITS = {"float32": 24, "float64": 53}


def judged(st, rg, dtype, sigma=None, compute=None):
    """The solver's answers and judge_multi's verdict against the range truth (started also
    from the solver's branches, as the harness does)."""
    sol = roundoff.multilaterate(
        st, rg, method=NAME, dtype=dtype, compute_dtype=compute, sigma=sigma
    )
    starts = np.stack([np.asarray(sol.upper, float), np.asarray(sol.lower, float)], axis=1)
    ref = truth.multilaterate(st, rg, objective="range", dtype=dtype, sigma=sigma, starts=starts)
    up = np.asarray(st, dtype=dtype)
    verdict = judge_multi(
        sol.upper, sol.lower, sol.status, ref.to_float64_pair(), ref.status, up, BITS[dtype]
    )
    return sol, ref, verdict


def block(family, dtype, n, index, count, seed=None):
    fam = load_multi_families()[family]
    if seed is not None:
        fam = dataclasses.replace(fam, seed=seed)
    return fam.generate(dtype, n, index, count)


@pytest.mark.parametrize(("n", "seed"), [(4, 91), (7, 92), (10, 93)])
def test_flat_valleys_about_a_line_are_solved_to_a_few_units(n, seed):
    # (On the report's seed, 400 cases at 1e-9: p99 2.2, max 8.1 units — the floor of the
    # residuals' last bit against a derivative along the ring of the offsets' size.)
    # 1e-9 of the room off a line: the valley's λ_min/λ_max is about 1e-12, where the
    # numpy newton answers NOT_CONVERGED in 39 of 40 cases; here every case is answered,
    # within 4 units of the exact minimizer (the stop rule's 8u·scale, rounded once).
    for index in (0, 1):
        b = block("m_near_collinear", "float64", n, index, 12, seed)
        sol, ref, v = judged(b.stations, b.ranges, "float64")
        assert (np.asarray(ref.status) == 0).all()
        assert (np.asarray(sol.status) == 0).all(), sol.status
        assert v["e_u"].max() <= 4, (index, v["e_u"].max())


@pytest.mark.parametrize("seed", [31, 32])
def test_nearly_coplanar_float32_sets_are_not_called_coplanar(seed):
    # 1e-6 off a plane in float32: the rounded singular values say coplanar, the exact
    # stations are not; the exact test keeps COPLANAR_STATIONS where they are (eps = 0).
    for index, exactly in ((0, True), (2, False)):
        b = block("m_near_coplanar", "float32", 6, index, 16, seed)
        sol, ref, v = judged(b.stations.astype(np.float32), b.ranges, "float32")
        cop = (np.asarray(sol.status) & int(Status.COPLANAR_STATIONS)) != 0
        ref_cop = (np.asarray(ref.status) & int(Status.COPLANAR_STATIONS)) != 0
        assert (cop == ref_cop).all() and cop.all() == exactly
        if not exactly:
            assert v["e_u"].max() <= 4


@pytest.mark.parametrize(
    ("dtype", "compute", "limit"),
    [("float64", None, 4.0), ("float32", None, 4.0), ("float32", "float64", 2.0)],
)
def test_every_family_answers_where_the_truth_does_within_a_few_units(dtype, compute, limit):
    # A few cases of every block of every family (other seeds than the report's), with
    # the family's σ: no loss, and e_u (the nearer branch where one side says ambiguous)
    # within limit (measured worst 1.2 / 1.7 / 1.1 units on these cases; about a line the
    # point is a double word, without which float32 stopped up to 81 units off at 1e-6).
    worst = 0.0
    for name, fam in load_multi_families().items():
        fam = dataclasses.replace(fam, seed=fam.seed + 1000)
        for index in range(len(fam.values)):
            b = fam.generate(dtype, fam.stations[index % len(fam.stations)], index, 3)
            sig = b.sigma[:, None]
            _, _, v = judged(b.stations.astype(dtype), b.ranges, dtype, sig, compute)
            answered = ~np.isnan(v["e_u"])
            assert np.isfinite(v["e_u"][answered]).all(), (name, index, v["e_u"])
            assert v["status_ok"].all(), (name, index)
            if answered.any():
                worst = max(worst, float(v["e_u"][answered].max()))
    assert worst <= limit, worst


def test_float32_runs_in_float32_and_differs_from_its_float64_twin():
    b = block("m_noise", "float32", 6, 2, 40)
    st = b.stations.astype(np.float32)
    s32 = roundoff.multilaterate(st, b.ranges, method=NAME, dtype="float32")
    mix = roundoff.multilaterate(
        st, b.ranges, method=NAME, dtype="float32", compute_dtype="float64"
    )
    assert s32.upper.dtype == np.float32 and s32.compute_dtype == np.float32
    assert mix.compute_dtype == np.float64 and mix.upper.dtype == np.float32
    assert (s32.upper != mix.upper).any()
    assert np.abs(s32.upper.astype(float) - mix.upper).max() < 1e-4


def test_bad_cases_are_flagged_and_the_rest_of_the_batch_is_unaffected():
    b = block("m_uwb_room", "float64", 6, 0, 6)
    st, rg = b.stations.copy(), b.ranges.copy()
    clean = roundoff.multilaterate(st, rg, method=NAME)
    rg[1, 2] = np.nan
    st[2] = 0.0  # coincident stations
    st[3, :, 1:] = 0.0  # on a line: a circle of minimizers
    sol = roundoff.multilaterate(st, rg, method=NAME)
    status = np.asarray(sol.status)
    assert status[1] & int(Status.INVALID_INPUT)
    assert status[2] & int(Status.DEGENERATE_STATIONS) and status[3] & int(
        Status.DEGENERATE_STATIONS
    )
    assert np.isnan(sol.upper[1:4]).all()
    keep = [0, 4, 5]
    assert (sol.upper[keep] == clean.upper[keep]).all() and (status[keep] == 0).all()
    empty = roundoff.multilaterate(np.zeros((0, 5, 3)), np.zeros((0, 5)), method=NAME)
    assert empty.upper.shape == (0, 3)


def test_exactly_coplanar_stations_give_the_mirror_pair():
    st = np.array([[[0, 0, 0], [6, 0, 0], [0, 5, 0], [6, 5, 0], [3, 2, 0]]], dtype=float)
    p = np.array([2.0, 1.5, 1.25])
    rg = np.sqrt(((st - p) ** 2).sum(axis=2))
    sol = roundoff.multilaterate(st, rg, method=NAME)
    assert int(sol.status[0]) == int(Status.COPLANAR_STATIONS)
    assert np.abs(sol.upper[0] - p).max() < 1e-14
    assert np.abs(sol.lower[0] - p * [1, 1, -1]).max() < 1e-14


@pytest.mark.parametrize(("dtype", "k"), [("float64", 40), ("float64", -40), ("float32", 9)])
def test_an_exact_power_of_two_scales_every_answer_exactly(dtype, k):
    b = block("m_noise", dtype, 6, 3, 20)
    st = b.stations.astype(dtype)
    one = roundoff.multilaterate(st, b.ranges, method=NAME, dtype=dtype)
    big = roundoff.multilaterate(np.ldexp(st, k), np.ldexp(b.ranges, k), method=NAME, dtype=dtype)
    assert (np.ldexp(one.upper, k) == big.upper).all() and (one.status == big.status).all()


def _route(st, rg):
    """The kernel's iterations per case: +1000 for each start beyond the first."""
    from roundoff.methods.compiled._range_solve import solve_batch
    from roundoff.multi._common import centred, shape_flags

    st, rg = np.ascontiguousarray(st), np.ascontiguousarray(rg)
    cop, col, nor = shape_flags(centred(st)[1])
    up, lo = np.empty((len(st), 3)), np.empty((len(st), 3))
    code, iters = np.zeros(len(st), np.int8), np.zeros(len(st), np.int32)
    solve_batch(st, rg, np.ones_like(rg), cop, col, np.ascontiguousarray(nor), up, lo, code, iters)
    return iters // 1000, code


def _scattered(ratios):
    """Eight stations whose scatter has eigenvalues proportional to (r0, r1, 1)."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    st = signs * np.sqrt(np.array([ratios[0], ratios[1], 1.0])) * 5 + [1.0, 2.0, 3.0]
    p = np.array([2.0, -1.0, 7.0])
    return st[None], np.sqrt(((st - p) ** 2).sum(axis=1))[None]


def test_the_ring_and_flat_routes_start_at_their_thresholds():
    from roundoff.methods.compiled._range_solve import FLAT, RING, RING_STARTS

    # σ₁/σ₂ just below RING: RING_STARTS angles about the line; just above: not.
    assert _route(*_scattered((0.5 * RING * 1e-2, 0.5 * RING)))[0][0] == RING_STARTS - 1
    assert _route(*_scattered((0.5 * RING * 1e-2, 2 * RING)))[0][0] == 1
    # σ₀/σ₂ just below FLAT: both sides of the plane; just above: one start.
    assert _route(*_scattered((0.5 * FLAT, 1.0)))[0][0] == 1
    assert _route(*_scattered((2 * FLAT, 1.0)))[0][0] == 0


def test_a_start_that_cannot_settle_is_not_converged():
    from roundoff.methods.compiled._range_solve import refine_batch

    b = block("m_uwb_room", "float64", 6, 0, 4)
    st = np.ascontiguousarray(b.stations)
    far = np.full((4, 3), 1e3)
    for steps, settled in ((2, False), (200, True)):
        x, ok = np.empty((4, 3)), np.zeros(4, dtype=bool)
        rg = np.ascontiguousarray(b.ranges)
        refine_batch(st, rg, np.ones_like(rg), far, steps, x, ok)
        assert ok.all() == settled and (ok.any() or not settled)


def test_the_side_search_finds_both_candidates_to_a_few_units_about_a_line():
    # 1e-3 of the room off a line: the ring's other side is reached by the solver's own
    # cylindrical iteration; the flag is the truth's on every case, and both candidates of
    # the ambiguous ones are within 4 units of the truth's (a Cartesian search from the
    # centred, rounded stations left them 10-58 units off).
    b = block("m_near_collinear", "float64", 8, 2, 40)
    sol, ref, v = judged(b.stations, b.ranges, "float64", b.sigma[:, None])
    amb = (np.asarray(ref.status) & AMB) != 0
    assert amb.sum() >= 3
    assert (((np.asarray(sol.status) & AMB) != 0) == amb).all()
    assert v["e_u"][amb].max() <= 4 and v["e_u"].max() <= 4


def test_exact_shape_is_the_truths_test_to_the_last_bit():
    from roundoff.truth.intmat import exact_shape

    plane = np.array([[0, 0, 0], [6, 0, 0], [0, 5, 0], [6, 5, 0], [3, 2, 0]], dtype=float)
    line = np.array([[k, 2 * k, -k] for k in range(5)], dtype=float) * 0.75
    off = plane.copy()
    off[4, 2] = np.nextafter(0.0, 1.0)  # one subnormal off the plane
    bent = line.copy()
    bent[3, 0] = np.nextafter(bent[3, 0], 10.0)  # one ulp off the line
    cop, col = exact_shape(np.stack([plane, line, off, bent]))
    assert cop.tolist() == [True, True, False, True]
    assert col.tolist() == [False, True, False, False]


@pytest.mark.parametrize("seed", range(4))
def test_well_spread_is_a_sufficient_test_of_the_flat_ratio(seed):
    from roundoff.methods.compiled._range_solve import FLAT, _well_spread

    # 4 det S / tr³ S > FLAT must imply σ₀/σ₂ > FLAT for every scatter matrix.
    rng = np.random.default_rng(seed)
    for _ in range(400):
        a = rng.standard_normal((6, 3)) * rng.uniform(1e-3, 1, 3)
        S = np.ascontiguousarray(a.T @ a)
        ev = np.linalg.eigvalsh(S)
        if _well_spread(S.copy()):
            assert ev[0] > FLAT * ev[2]
