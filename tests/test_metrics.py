"""Metrics on hand-made cases with known errors, and κ against finite differences."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roundoff import cases, metrics, truth
from roundoff.core.solution import Solution
from roundoff.core.status import Status
from tests.test_truth import mp_formula12, mp_formula12_values

ST = np.array([[0.0, 0, 0], [4, 0, 0], [0, 4, 0]])
RG = np.array([3.0, 3.0, 3.0])  # exact solutions (2, 2, ±1), S = 4


def _solution(upper, lower, dtype="float64"):
    dt = np.dtype(dtype)
    return Solution(np.array(upper, dt), np.array(lower, dt), np.array(0, np.uint8), "hand", dt, dt)


def test_error_in_units_of_a_known_displacement():
    ref = truth.solve(ST, RG)
    up, lo = ref.to_float64()
    np.testing.assert_array_equal(up, [2.0, 2.0, 1.0])
    u = 2.0**-53
    S = 4.0
    shifted = _solution(up + [3 * u * S, 0, 0], lo)  # 2 + 3·2⁻⁵¹ is a float
    assert metrics.error_in_units(shifted, ref, ST) == 3.0  # exact by construction
    assert metrics.error_in_units(_solution(up, lo), ref, ST) == 0.0
    bits = metrics.bits_lost(np.array([3.0, 0.5, np.nan]))
    assert bits[:2].tolist() == pytest.approx([np.log2(3.0), 0.0])
    assert np.isnan(bits[2])  # no accuracy to report is not a perfect answer


def test_bits_lost_are_capped_at_the_precision_and_no_answer_loses_all_of_them():
    e_u = np.array([2.0**10, 2.0**70, np.inf, np.nan])
    for dtype, p in (("float32", 24), ("float64", 53)):
        bits = metrics.bits_lost(e_u, metrics.precision_bits(dtype))
        assert bits[:3].tolist() == [10.0, p, p]
        assert np.isnan(bits[3])


def test_judge_makes_a_missing_answer_a_total_loss_and_status_cases_status_only():
    st = np.array([ST, ST, [[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]])
    rg = np.array([RG, RG, [1.0, 1.0, 1.0]])
    ref = truth.solve(st, rg)
    up, lo = ref.rounded()
    up, lo = up.copy(), lo.copy()
    up[1] = np.nan
    status = np.array([0, int(Status.OVERFLOW), int(Status.DEGENERATE_STATIONS)], np.uint8)
    sol = Solution(up, lo, status, "x", np.dtype(np.float64), np.dtype(np.float64))
    kappa = metrics.condition_number(st, rg, ref)
    j = metrics.judge(sol, ref, st, kappa)
    assert j.lost.tolist() == [False, True, False]
    assert j.bits_lost[0] == 0.0 and j.bits_lost[1] == 53.0 and np.isnan(j.bits_lost[2])
    assert np.isinf(j.e_u[1]) and np.isinf(j.rho[1])
    assert j.by_status.tolist() == [False, False, True] and j.status_right[2]


def test_bits_of_error_counts_floats_between():
    ref = truth.solve(ST, RG)
    up, lo = ref.rounded()
    x = up.copy()
    for _ in range(7):  # 7 floats away in the first coordinate
        x[0] = np.nextafter(x[0], np.inf)
    sol = _solution(x, lo)
    assert metrics.bits_of_error(sol, ref) == pytest.approx(3.0)  # log2(1 + 7)
    assert metrics.bits_of_error(_solution(up, lo), ref) == 0.0
    f32 = truth.solve(ST, RG, dtype="float32")
    u32, l32 = f32.rounded()
    y = u32.copy()
    y[2] = np.nextafter(y[2], np.float32(-np.inf))
    assert metrics.bits_of_error(_solution(y, l32, "float32"), f32) == pytest.approx(1.0)


def _kappa_fd(st, rg, S):
    """Finite differences at 300 bits: Σ_j |Δp_i / (δ x_j)| |x_j|, max over i and branches."""
    x = [float(v) for v in st.ravel()] + [float(v) for v in rg]
    delta = mpmath.mpf(2) ** -90
    with mpmath.workprec(400):
        base = mp_formula12(st, rg, 400)
        sums = [mpmath.mpf(0)] * 6
        for j, xj in enumerate(x):
            if xj == 0:
                continue
            # Perturb one input, relatively, through the same mpmath evaluation.
            step = delta * abs(mpmath.mpf(xj))
            st2 = [mpmath.mpf(v) for v in x]
            st2[j] += step
            pert = mp_formula12_values(st2, 400)
            sums = [s + abs(pv - bv) / delta for s, pv, bv in zip(sums, pert, base, strict=True)]
        return float(max(sums) / S)


@pytest.mark.parametrize("family", ["generic", "near_plane", "cap", "foot_near_edge", "far"])
def test_kappa_matches_high_precision_finite_differences(family):
    fam = cases.load_families()[family]
    b = fam.generate("float64", instances=2 if len(fam.sweep.values) > 3 else 8)
    ref = truth.solve(b.stations, b.ranges)
    kappa = metrics.condition_number(b.stations, b.ranges, ref)
    S = metrics.coordinate_scale(b.stations, ref)
    checked = 0
    for i in range(0, b.ranges.shape[0], max(1, b.ranges.shape[0] // 6)):
        if ref.status[i] != 0:
            continue
        fd = _kappa_fd(b.stations[i], b.ranges[i], S[i])
        assert kappa[i] == pytest.approx(fd, rel=1e-2), (i, b.values[i])
        checked += 1
    assert checked >= 3


def test_kappa_is_infinite_on_the_plane_and_nan_without_solution():
    rg = np.array([[4.0, 5.0, 7.0], [1.0, 1.5, 1.2]])
    st = np.array([[0.0, 0, 0], [3, 0, 0], [0, -3, 0]])
    ref = truth.solve(st, rg)
    k = metrics.condition_number(st, rg, ref)
    assert np.isinf(k[0]) and np.isnan(k[1])
    assert metrics.stability_ratio(np.array([2.0]), np.array([4.0]))[0] == 0.5


def test_band_constants_are_pinned_just_inside_and_just_outside():
    """BAND and BAND_HEIGHT2 decide in_band: 5% inside is in, 5% outside is out (doubling
    either constant moves the outside case in, halving moves the inside case out)."""
    from roundoff import truth
    from roundoff.core.dtypes import unit_roundoff
    from roundoff.metrics import BAND, BAND_HEIGHT2, near_boundary

    st = np.array([[[0.0, 0, 0], [4, 0, 0], [0, 4, 0]]] * 2)
    # A real solution at height 1e-3, and inconsistent ranges (a range too short).
    rg = np.array([np.linalg.norm(st[0] - [1.0, 1.0, 1e-3], axis=1), [0.2, 3.5, 3.5]])
    ref = truth.solve(st, rg, dtype="float64")
    assert list(ref.status) == [0, int(Status.NO_REAL_SOLUTION)]
    u = unit_roundoff("float64")
    S = np.full(2, 4.0)
    height = np.asarray(ref.intermediates["height"], dtype=np.float64)
    L = rg.max(axis=1)
    d4_shape = np.abs(ref.intermediates["D4_rel"]) * ref.intermediates["shape"]
    for factor, inside in ((1.05, True), (0.95, False)):
        kappa = np.full(2, height[0] / (S[0] * u * BAND)) * factor
        assert bool(near_boundary(ref, kappa, rg, S)[0]) is inside
        # The inconsistent case: S sets the bound 256 u S / L against |D4| shape.
        S2 = np.full(2, d4_shape[1] * L[1] / (BAND_HEIGHT2 * u)) * factor
        assert bool(near_boundary(ref, np.zeros(2), rg, S2)[1]) is inside


def test_report_quantiles_are_numpys_linear_quantile_bit_for_bit():
    """The report's quantile (NaN dropped, inf ranked as the largest finite values) is
    numpy's default quantile on those values, bit for bit, at every size and q."""
    import warnings

    from roundoff.analysis.table import quantiles

    rng = np.random.default_rng(7)
    big = np.finfo(np.float64).max
    for t in range(3000):
        n = int(rng.integers(1, 40)) if t % 50 else int(rng.integers(1000, 5000))
        x = rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300)
        if t % 3 == 0:
            x[rng.integers(0, n, 3)] = np.inf
        if t % 7 == 0:
            x[rng.integers(0, n, 2)] = -np.inf
        if t % 5 == 0:
            x[rng.integers(0, n, 2)] = np.nan
        if t % 11 == 0:
            x = np.round(x * 1e-300 * 10.0 ** rng.integers(0, 4))  # ties between neighbours
        qs = [*rng.random(3).tolist(), 0.0, 0.5, 0.9, 0.99, 1.0]
        kept = x[~np.isnan(x)]
        got = quantiles(x, qs)
        if not kept.size:
            assert np.isnan(got).all()
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # numpy's own overflow at ±big
            v = np.quantile(np.where(np.isinf(kept), np.sign(kept) * big, kept), np.array(qs))
        want = np.where(np.abs(v) >= big / 2, np.copysign(np.inf, v), v)
        np.testing.assert_array_equal(got, want)


@given(
    st.lists(st.sampled_from(["b", "a", "m_x", "ab", "", "zz"]), min_size=0, max_size=40),
    st.lists(st.booleans(), min_size=40, max_size=40),
)
@settings(max_examples=60, deadline=None)
def test_column_codes_agree_with_the_plain_string_operations(words, mask):
    # The report's grouping reads string columns through cached integer codes (built from
    # pyarrow's dictionary); every answer must be the one the strings themselves give.
    import pyarrow as pa

    from roundoff.analysis.table import columns, distinct, equal, first_seen, groups
    from roundoff.report.context import total_cases

    n = len(words)
    table = pa.table(
        {
            "family": pa.array(words, type=pa.string()),
            "dtype": pa.array([("float32", "float64")[i % 2] for i in range(n)]),
            "case_id": pa.array([i % 3 for i in range(n)], type=pa.int64()),
        }
    )
    cols = columns(table)
    a = cols["family"]
    values, codes = distinct(a)
    assert values.tolist() == sorted(set(words))
    assert values[codes].tolist() == words
    assert first_seen(a) == list(dict.fromkeys(words))
    sel = np.array(mask[:n], dtype=bool)
    assert first_seen(a, sel) == list(dict.fromkeys(np.array(words, dtype=object)[sel].tolist()))
    for w in ["a", "m_x", "absent", ""]:
        assert equal(a, w).tolist() == [x == w for x in words]
    by_index = groups(cols, ["family"], np.flatnonzero(sel))
    by_mask = groups(cols, ["family"], sel)
    assert [(k, i.tolist()) for k, i in by_index] == [(k, i.tolist()) for k, i in by_mask]
    assert total_cases(cols) == len(
        set(zip(words, cols["dtype"].tolist(), cols["case_id"].tolist(), strict=True))
    )
