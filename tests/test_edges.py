"""stable and compensated at every scale and shape; statuses that agree with the exact
problem for every method (issue 13): the reported reproducers, then properties over
the shapes they stand for (far apex, mixed magnitudes, range ends, exact tangency,
exact degeneracy), drawn in any station order."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import roundoff
from roundoff import truth
from roundoff.cases import strategies
from roundoff.core.status import Status
from roundoff.metrics import (
    condition_number,
    coordinate_scale,
    error_in_units,
    near_boundary,
    stability_ratio,
)

h = float.fromhex
METHODS = [m for m in roundoff.method_names() if not m.startswith("lsq")]
OURS = ("stable", "compensated")

# Stations row by row, then ranges, as the issue reported them.
FAR_APEX_64 = (
    [
        [h("0x1.c9c38p+24"), h("0x1.312dp+25"), h("0x1.312dp+26")],
        [0, 0, 0],
        [h("0x1.5798ee2308c3ap-28"), h("0x1.9c511dc3a41dfp-28"), h("-0x1.e1094d643f784p-28")],
    ],
    [h("0x1.67e0b8997edc0p+26"), h("0x1.fd6efe4c9b8a4p-1"), h("0x1.fd6efe4e558f8p-1")],
    "float64",
)
FAR_APEX_32 = (
    [
        [h("0x1.24f8p+18"), h("0x1.86ap+18"), h("0x1.86ap+19")],
        [0, 0, 0],
        [h("0x1.0624dep-11"), h("0x1.3a92a4p-11"), h("-0x1.6f0068p-11")],
    ],
    [h("0x1.cca4a6p+19"), h("0x1.fd6efep-1"), h("0x1.fd71b4p-1")],
    "float32",
)
NEAR_OVERFLOW_32 = (
    [
        [h("0x1.2ced32p+126"), 0, 0],
        [h("-0x1.2ced32p+126"), h("0x1.e17b84p+122"), 0],
        [0, h("0x1.2ced32p+126"), 0],
    ],
    [h("0x1.3b9d4cp+126"), h("0x1.6cdaa4p+126"), h("0x1.1d7be8p+126")],
    "float32",
)
NEAR_OVERFLOW_64 = (
    (np.ldexp(np.array(NEAR_OVERFLOW_32[0]), 896)).tolist(),
    (np.ldexp(np.array(NEAR_OVERFLOW_32[1]), 896)).tolist(),
    "float64",
)
TINY_SPACING_32 = (
    [
        [h("0x1p-120"), h("-0x1p-120"), h("0x1p-121")],
        [h("0x1.0004p-120"), h("-0x1p-120"), h("0x1p-121")],
        [h("0x1.000134p-120"), h("-0x1.fff8ccp-121"), h("0x1p-121")],
    ],
    [h("0x1.b87p-135"), h("0x1.f068p-135"), h("0x1.dadp-135")],
    "float32",
)
ALL_SUBNORMAL_32 = (
    [[0, 0, 0], [h("0x1p-135"), 0, 0], [h("0x1.333p-137"), h("0x1.ccdp-136"), 0]],
    [h("0x1.b87p-136"), h("0x1.f068p-136"), h("0x1.dadp-136")],
    "float32",
)
REPRODUCERS = {
    "far_apex_64": FAR_APEX_64,
    "far_apex_32": FAR_APEX_32,
    "near_overflow_32": NEAR_OVERFLOW_32,
    "near_overflow_64": NEAR_OVERFLOW_64,
    "tiny_spacing_32": TINY_SPACING_32,
    "all_subnormal_32": ALL_SUBNORMAL_32,
}


def _measure(stations, ranges, dtype, method, permutation=(0, 1, 2)):
    st_ = np.asarray(stations, dtype=np.float64)[list(permutation)].astype(dtype)
    rg = np.asarray(ranges, dtype=np.float64)[list(permutation)].astype(dtype)
    ref = truth.solve(st_, rg, dtype=dtype)
    sol = roundoff.trilaterate(st_, rg, method=method, dtype=dtype)
    e_u = error_in_units(sol, ref, st_)
    kappa = condition_number(st_, rg, ref)
    band = near_boundary(ref, kappa, rg, coordinate_scale(st_, ref))
    return sol, ref, float(e_u), float(stability_ratio(e_u, kappa)), float(kappa), bool(band)


PERMUTATIONS = [(0, 1, 2), (1, 2, 0), (2, 0, 1), (1, 0, 2), (0, 2, 1), (2, 1, 0)]


@pytest.mark.parametrize("perm", PERMUTATIONS, ids=lambda p: "".join(map(str, p)))
@pytest.mark.parametrize("name", list(REPRODUCERS))
def test_reported_reproducers_answer_ok_within_targets_in_every_station_order(name, perm):
    stations, ranges, dtype = REPRODUCERS[name]
    for method in OURS:
        sol, ref, e_u, rho, kappa, _ = _measure(stations, ranges, dtype, method, perm)
        assert int(ref.status) == 0
        assert int(sol.status) == 0, (method, Status(int(sol.status)))
        assert sol.upper.dtype == np.dtype(dtype)
        assert rho <= 10.0, (method, rho, kappa)
        if method == "compensated":
            assert e_u <= 2.0, e_u


def test_unscaled_answers_keep_their_magnitude_near_overflow_and_below_the_normal_range():
    # The unscale factor 2^(k1 + k2) is applied as two representable factors: neither the
    # answer near 2^127 overflows, nor the tiny-spacing answer collapses onto a station.
    for case in (NEAR_OVERFLOW_32, TINY_SPACING_32, ALL_SUBNORMAL_32):
        stations, ranges, dtype = case
        sol, ref, *_ = _measure(stations, ranges, dtype, "stable")
        exact_up = ref.to_float64()[0]
        assert np.all(np.isfinite(sol.upper))
        # The answer differs from every station (the collapse gave p1 exactly).
        assert not np.any(np.all(sol.upper == np.asarray(stations, dtype=dtype), axis=-1))
        # Below the normal range the dtype's resolution is the subnormal spacing.
        scale = max(np.abs(exact_up).max(), float(np.finfo(dtype).tiny))
        assert np.max(np.abs(sol.upper.astype(np.float64) - exact_up)) <= 16 * scale * 2.0**-24


def test_methods_with_powers_of_lengths_say_underflow_not_degenerate_below_the_normal_range():
    stations, ranges, dtype = ALL_SUBNORMAL_32
    for method in METHODS:
        sol = roundoff.trilaterate(stations, ranges, method=method, dtype=dtype)
        # certified has no underflow risk to flag: its bound covers the subnormal range.
        expected = Status.OK if method in (*OURS, "certified") else Status.UNDERFLOW
        assert Status(int(sol.status)) == expected, method


@pytest.mark.parametrize(
    "stations",
    [
        [[-3, 0, 0], [-4, 0, 0], [0, 0, 0]],
        [[0, 0, 0], [1, 1, 1], [2, 2, 2]],
        [[5, 5, 5], [5, 5, 5], [1, 2, 3]],
        [[1e300, 0, 0], [-1e300, 0, 0], [0.5e300, 0, 0]],
        [[0, 0, 0], [2.0**-1074, 0, 0], [2.0**-1073, 0, 0]],
    ],
)
def test_exactly_degenerate_stations_are_degenerate_for_every_method(stations):
    point = np.array([-2.0, 5.0, 1.0])
    diff = np.asarray(stations, dtype=float) - point
    m = np.abs(diff).max()
    ranges = np.linalg.norm(diff / m, axis=1) * m  # no overflow at 1e300
    for dtype in ("float32", "float64"):
        for method in METHODS:
            sol = roundoff.trilaterate(stations, ranges, method=method, dtype=dtype)
            flag = Status(int(sol.status))
            # float32 may round 1e300 to inf: then the input overflow is the answer.
            assert flag in (Status.DEGENERATE_STATIONS, Status.OVERFLOW), (method, dtype, flag)
            with np.errstate(over="ignore"):
                representable = np.isfinite(np.asarray(stations, dtype=dtype)).all()
            if representable:
                assert flag == Status.DEGENERATE_STATIONS, (method, dtype)
            assert np.isnan(sol.upper).all()


def test_exact_degeneracy_is_a_property_of_the_rounded_input():
    # Collinear in float64 (0.1, 0.2, 0.3 scaled by 3 are not exact binary multiples),
    # decided on the values the dtype holds.
    from roundoff.kernels.signs import exactly_degenerate

    st_ = np.array(
        [[[0.0, 0, 0], [1, 2, 3], [2, 4, 6]], [[0.0, 0, 0], [0.1, 0.2, 0.3], [0.3, 0.6, 0.9]]]
    )
    exact = [bool(v) for v in exactly_degenerate(st_)]
    assert exact[0] is True
    # 0.3·(1, 2, 3) is not exactly 3 × 0.1·(1, 2, 3) in binary: the check is exact.
    from fractions import Fraction

    a = [Fraction(x) for x in st_[1, 1]]
    b = [Fraction(x) for x in st_[1, 2]]
    collinear = a[0] * b[1] == a[1] * b[0] and a[1] * b[2] == a[2] * b[1]
    assert exact[1] is collinear


def _check_against_truth(case, dtype):
    stations, ranges = case
    ref = truth.solve(stations, ranges, dtype=dtype)
    kappa = condition_number(stations, ranges, ref)
    S = coordinate_scale(stations, ref)
    band = bool(near_boundary(ref, kappa, ranges, S))
    for method in OURS:
        sol = roundoff.trilaterate(stations, ranges, method=method, dtype=dtype)
        if int(ref.status) != 0 and not band:
            assert int(sol.status) == int(ref.status), (method, sol.status, ref.status)
        if int(ref.status) == 0 and not band:
            assert int(sol.status) == 0, (method, Status(int(sol.status)))
            e_u = error_in_units(sol, ref, stations)
            rho = float(stability_ratio(e_u, kappa))
            assert rho <= 10.0, (method, rho, float(kappa))
            u = 2.0**-24 if dtype == "float32" else 2.0**-53
            if method == "compensated":
                # Double-word arithmetic is backward stable in u²: err ≲ u S + κ u² S, so
                # e_u ≤ 2 wherever κ u ≤ 1, and ≤ 2 κ u beyond (measured: ≤ 1.3 and ≤ 0.95 κu).
                assert float(e_u) <= 2.0 * max(1.0, float(kappa) * u), (float(e_u), float(kappa))


EDGE_SHAPES = [
    strategies.far_apex,
    strategies.mixed_magnitudes,
    strategies.range_ends,
    strategies.exact_tangency,
]


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("shape", EDGE_SHAPES, ids=lambda s: s.__name__)
def test_stable_and_compensated_bounded_with_true_statuses_on_the_edge_shapes(shape, dtype):
    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(shape(dtype=dtype))
    def check(case):
        _check_against_truth(case, dtype)

    check()


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_every_method_degenerate_on_random_exactly_collinear_stations(dtype):
    @settings(max_examples=60, deadline=None)
    @given(strategies.exact_collinear(dtype=dtype), st.sampled_from(METHODS))
    def check(case, method):
        stations, ranges = case
        sol = roundoff.trilaterate(stations, ranges, method=method, dtype=dtype)
        assert Status(int(sol.status)) == Status.DEGENERATE_STATIONS

    check()


def test_manolakis_precompute_flags_exactly_collinear_stations():

    k = roundoff.precompute([[-3, 0, 0], [-4, 0, 0], [0, 0, 0]])
    sol = k.solve([[1.0, 2.0, 3.0]])
    assert Status(int(sol.status[0])) == Status.DEGENERATE_STATIONS
