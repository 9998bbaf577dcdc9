"""Property tests over the near-degenerate strategies, for every method × precision.

Stated multiples below were measured (400 examples per strategy, see the
constants' comments), not chosen to pass.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import roundoff
from roundoff import Status, metrics, truth
from roundoff.cases import strategies
from roundoff.harness import PRECISIONS
from roundoff.kernels.signs import _filtered

METHODS = roundoff.method_names(expensive=False)
PRECS = list(PRECISIONS)


def _solve(case, method, precision):
    dtype, compute = PRECISIONS[precision]
    stations, ranges = (np.asarray(a, dtype=dtype) for a in case)
    sol = roundoff.trilaterate(stations, ranges, method=method, dtype=dtype, compute_dtype=compute)
    return stations, ranges, sol


def _data_dtype(precision):
    return PRECISIONS[precision][0]


@pytest.mark.parametrize("precision", PRECS)
@pytest.mark.parametrize("method", METHODS)
def test_no_exception_and_finite_outputs_when_ok(method, precision):
    @given(strategies.any_case(_data_dtype(precision)))
    def check(case):
        _, _, sol = _solve(case, method, precision)
        if sol.status == Status.OK or sol.status == Status.NO_REAL_SOLUTION:
            assert np.isfinite(sol.upper).all() and np.isfinite(sol.lower).all()
        else:
            assert np.isnan(sol.upper).all()

    check()


# Away from a boundary: the exact D3 and D4 exceed K u M, M the magnitude of
# their expansion with absolute values (the sign filter's bound), u the
# compute dtype's unit roundoff, and every intermediate stays inside the
# dtype's range.
BOUNDARY_K = 2.0**12


def _away_from_boundaries(stations, ranges, compute):
    f = _filtered(stations.astype(np.float64)[None], ranges.astype(np.float64)[None])
    info = np.finfo(compute)
    u = float(info.eps) / 2
    ref = truth.solve(stations, ranges, dtype=stations.dtype)
    D4 = float(ref.D4)
    mag = float(f["mF"][0]) / 4
    in_range = float(info.tiny) * 2**40 < mag < float(info.max) / 2**40
    return ref, in_range and abs(D4) > BOUNDARY_K * u * mag and float(ref.D3) > 0


moderate = st.one_of(
    strategies.near_plane(min_log_height=-1.0, max_offset=0.0),
    strategies.near_plane(min_log_height=-1.0, max_offset=0.0, exact_zero=False),
    strategies.mixed_magnitudes(),
    strategies.near_plane(),
    strategies.thin_triangle(),
    strategies.far_from_origin(),
    strategies.inconsistent_ranges(),
    strategies.both_singularities(),
)


@pytest.mark.parametrize("precision", PRECS)
@pytest.mark.parametrize("method", METHODS)
def test_status_agrees_with_truth_away_from_boundaries(method, precision):
    compute = PRECISIONS[precision][1]

    reached = []

    @settings(max_examples=80, deadline=None)
    @given(moderate)
    def check(case):
        stations, ranges, sol = _solve(case, method, precision)
        ref, away = _away_from_boundaries(stations, ranges, compute)
        if away:
            reached.append(1)
            assert int(sol.status) == int(ref.status)

    check()
    # The property is only as good as the cases that reach it.
    assert len(reached) >= 10, len(reached)


def _rho(case, method, precision):
    stations, ranges, sol = _solve(case, method, precision)
    ref = truth.solve(stations, ranges, dtype=stations.dtype)
    kappa = metrics.condition_number(stations, ranges, ref)
    e_u = metrics.error_in_units(sol, ref, stations)
    return float(e_u), float(kappa), sol, ref, stations, ranges


well_shaped = st.one_of(strategies.near_plane(), strategies.far_from_origin())

# formula12 on well-shaped station triangles: measured max ρ 11.4 (float32),
# 90 (float64) over 400 examples each of near_plane and far_from_origin.
FORMULA12_RHO = 256.0


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_formula12_within_stated_multiple_of_u_kappa_S_on_well_shaped_stations(precision):
    @given(well_shaped)
    def check(case):
        e_u, kappa, sol, ref, *_ = _rho(case, "formula12", precision)
        if int(ref.status) == Status.OK and int(sol.status) == Status.OK and np.isfinite(kappa):
            assert e_u <= FORMULA12_RHO * kappa

    check()


# kahan on well-shaped stations: backward stable except for identity (8)'s
# square root of a difference. The stated bound adds exactly that term: |B|
# computed as sqrt(B² + δ) with |δ| ≤ c u D3 D(p1,p2,p4) moves the foot point by
# |v| (sqrt(B² + δ) - |B|) / D3. On thin station triangles no such bound holds:
# D3 from the rounded edge lengths has relative error ~u/ε there (the lengths
# are ill-conditioned data for a needle's or cap's area); measured ρ up to
# 1.1e11 (float64) on thin_triangle.
KAHAN_RHO = 256.0
KAHAN_C8 = 16.0


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_kahan_within_stated_multiple_plus_identity_8_term(precision):
    @given(well_shaped)
    # Found by the dev profile: lengths ~2⁻¹¹ in float32 underflow Kahan's degree-12
    # product; it must come back flagged (UNDERFLOW), not as an answer.
    @example(
        (
            np.array([[0.0, 0, 0], [2.0**-11, 0, 0], [2.0**-12, 2.0**-11, 0]]),
            np.array([4.88281250e-05, 4.90716583e-04, 5.48094344e-04]),
        )
    )
    def check(case):
        e_u, kappa, sol, ref, stations, ranges = _rho(case, "kahan", precision)
        if not (
            int(ref.status) == Status.OK and int(sol.status) == Status.OK and np.isfinite(kappa)
        ):
            return
        u = float(np.finfo(precision).eps) / 2
        S = float(metrics.coordinate_scale(stations, ref))
        st64, r = stations.astype(np.float64), ranges.astype(np.float64)
        v1, v2 = st64[1] - st64[0], st64[2] - st64[0]
        s12, s13 = v1 @ v1, v2 @ v2
        n = np.cross(v1, v2)
        D3 = n @ n
        e1 = (s12 + r[0] ** 2 - r[1] ** 2) / 2
        e2 = (s13 + r[0] ** 2 - r[2] ** 2) / 2
        D124 = s12 * r[0] ** 2 - e1**2
        D134 = s13 * r[0] ** 2 - e2**2
        B2 = s12 * e2 - e1 * (v1 @ v2)
        B1 = (v1 @ v2) * e2 - e1 * s13
        term = 0.0
        for B, D, v in ((B2, D124, v2), (B1, D134, v1)):
            grown = np.sqrt(B * B + KAHAN_C8 * u * abs(D3 * D))
            term += np.linalg.norm(v) * (grown - abs(B)) / D3
        assert e_u <= KAHAN_RHO * kappa + term / (u * S)

    check()


# frame (the textbook local frame) is stable away from the base plane: measured max ρ
# 1.66 (far_from_origin), 4.89 (thin_triangle) and 3.12 (both_singularities) over 1500
# examples each per dtype. Near the plane no constant holds: ρ is heavy-tailed there
# (max 61 in float32 and 55 in float64 over 1500 examples, 754 in one run of 400), so
# near_plane is deliberately not in this property.
FRAME_RHO = 16.0


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_frame_within_stated_multiple_away_from_the_base_plane(precision):
    @given(
        st.one_of(
            strategies.far_from_origin(),
            strategies.thin_triangle(),
            strategies.both_singularities(),
        )
    )
    def check(case):
        e_u, kappa, sol, ref, *_ = _rho(case, "frame", precision)
        if int(ref.status) == Status.OK and int(sol.status) == Status.OK and np.isfinite(kappa):
            assert e_u <= FRAME_RHO * kappa

    check()


# stable (ours): measured max ρ 1.11 (float32) and 1.62 (float64, near_plane) over
# 1500 examples each of near_plane, far_from_origin, thin_triangle and
# both_singularities; the bound is that maximum with margin.
STABLE_RHO = 4.0


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_stable_within_stated_multiple_everywhere(precision):
    @given(st.one_of(well_shaped, strategies.thin_triangle(), strategies.both_singularities()))
    def check(case):
        e_u, kappa, sol, ref, *_ = _rho(case, "stable", precision)
        if int(ref.status) == Status.OK and int(sol.status) == Status.OK and np.isfinite(kappa):
            assert e_u <= STABLE_RHO * kappa

    check()


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_stable_never_overflows_or_underflows_where_the_solution_is_representable(precision):
    @given(strategies.extreme_magnitudes(dtype=_data_dtype(precision)))
    def check(case):
        stations, ranges, sol = _solve(case, "stable", precision)
        ref = truth.solve(stations, ranges, dtype=stations.dtype)
        if int(ref.status) in (Status.OK, Status.NO_REAL_SOLUTION):
            assert int(sol.status) & (Status.OVERFLOW | Status.UNDERFLOW) == 0

    check()


SCALE_EXACT = [m for m in METHODS if m != "numpy_det"]  # LU pivoting is not scale-free


def _normal_range(stations, ranges, degree, compute, k):
    """The smallest intermediates, ~|D4| L^(degree-6) and D3 L^(degree-4), stay normal
    before and after scaling."""
    ref = truth.solve(stations, ranges, dtype=stations.dtype)
    L = float(np.abs(stations[[1, 2, 2]] - stations[[0, 0, 1]]).max())
    info = np.finfo(compute)
    # The small quantities near the singularities: D4 (≈ h² L⁴) and D3 (≈ area² L⁰ ...).
    small = min(abs(float(ref.D4)) * L ** (degree - 6), float(ref.D3) * L ** (degree - 4))
    small *= 2.0 ** (degree * min(k, 0))
    big = L**degree * 2.0 ** (degree * max(k, 0))
    return small > float(info.tiny) * 2**30 and big < float(info.max) / 2**30


@pytest.mark.parametrize("precision", PRECS)
@pytest.mark.parametrize("method", SCALE_EXACT)
def test_power_of_two_scaling_commutes_exactly(method, precision):
    degree = roundoff.get_method(method).degree
    compute = PRECISIONS[precision][1]

    @given(
        st.one_of(
            strategies.near_plane(scale_exponents=(-8, 8)),
            strategies.thin_triangle(scale_exponents=(-8, 8)),
        ),
        st.integers(-6, 6),
    )
    def check(case, k):
        stations, ranges, sol = _solve(case, method, precision)
        if not _normal_range(stations, ranges, degree, compute, k):
            return  # gradual underflow rounds differently at different scales
        scaled = _solve((stations * 2.0**k, ranges * 2.0**k), method, precision)[2]
        assert int(scaled.status) == int(sol.status)
        # Exactness is the point: powers of two commute with every rounding.
        np.testing.assert_array_equal(scaled.upper, sol.upper * 2.0**k)
        np.testing.assert_array_equal(scaled.lower, sol.lower * 2.0**k)

    check()


@given(moderate, st.permutations([0, 1, 2]))
def test_exact_truth_is_invariant_under_station_permutation(case, perm):
    stations, ranges = case
    a = truth.solve(stations, ranges)
    b = truth.solve(stations[perm], ranges[perm])
    assert int(a.status) == int(b.status)
    if int(a.status) in (Status.OK, Status.NO_REAL_SOLUTION):
        ua, la = a.to_float64()
        ub, lb = b.to_float64()
        even = perm in ([0, 1, 2], [1, 2, 0], [2, 0, 1])
        # Exactness is the point: the truth is the same set, branch order by orientation.
        np.testing.assert_array_equal(ua, ub if even else lb)
        np.testing.assert_array_equal(la, lb if even else ub)
