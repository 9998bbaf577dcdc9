"""The public entry point: input checking, statuses, batch isolation, broadcasting."""

from __future__ import annotations

import numpy as np
import pytest

import roundoff
from roundoff import Status, truth

METHODS = roundoff.method_names(expensive=False)
STATIONS = np.array([[0.0, 0, 0], [3, 0, 0], [0, -3, 0]])


def test_registry_lists_design_methods_in_order():
    assert METHODS == [
        "naive",
        "formula12",
        "manolakis",
        "kahan",
        "frame",
        "numpy_det",
        "stable",
        "compensated",
        "certified",
    ]
    assert roundoff.DEFAULT_METHOD in METHODS


@pytest.mark.parametrize("method", METHODS)
def test_exactly_zero_height_gives_one_double_solution(method):
    # p4 = (0, 4, 0) lies on the base plane; the ranges 4, 5, 7 are exact integers.
    ref = truth.solve(STATIONS, [4.0, 5.0, 7.0])
    assert int(ref.status) == Status.OK and int(ref.sign_D4) == 0
    sol = roundoff.trilaterate(STATIONS, [4.0, 5.0, 7.0], method=method)
    assert int(sol.status) in (Status.OK, Status.NO_REAL_SOLUTION)
    assert np.allclose(sol.upper, [0, 4, 0], atol=1e-6)
    assert np.allclose(sol.lower, [0, 4, 0], atol=1e-6)


# manolakis is not in the list: its constants divide by det G before the
# ranges enter, so even integer data meet rounding there.
@pytest.mark.parametrize("method", ["naive", "formula12", "frame"])
def test_exactly_zero_height_is_ok_where_the_evaluation_is_exact(method):
    sol = roundoff.trilaterate(STATIONS, [4.0, 5.0, 7.0], method=method)
    assert int(sol.status) == Status.OK
    np.testing.assert_array_equal(sol.upper, sol.lower)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_inconsistent_ranges_return_the_foot_point(method, dtype):
    rg = [1.0, 1.5, 1.2]  # the three spheres have no common point
    ref = truth.solve(STATIONS, rg, dtype=dtype)
    assert int(ref.status) == Status.NO_REAL_SOLUTION
    foot, foot2 = ref.to_float64()
    np.testing.assert_array_equal(foot, foot2)
    sol = roundoff.trilaterate(STATIONS, rg, method=method, dtype=dtype)
    assert int(sol.status) == Status.NO_REAL_SOLUTION
    np.testing.assert_array_equal(sol.upper, sol.lower)
    assert np.allclose(sol.upper, foot, atol=1e-5 if dtype == "float32" else 1e-12)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "stations",
    [
        [[0, 0, 0], [1, 0, 0], [2, 0, 0]],  # collinear along an axis
        [[0, 0, 0], [1, 1, 1], [2, 2, 2]],  # along a diagonal
        [[-3, 0, 0], [-4, 0, 0], [0, 0, 0]],  # the middle station not in the middle
        [[0.5, 0.25, 0.125], [1, 0.5, 0.25], [1.5, 0.75, 0.375]],  # binary fractions
        [[3, -7, 2], [7, -15, 6], [-5, 9, -6]],  # p1 + t (4, -8, 4), t = 0, 1, -2
        [[1, 2, 3], [1, 2, 3], [4, 0, 1]],  # coincident
        [[5, 5, 5], [5, 5, 5], [5, 5, 5]],  # all at one point
    ],
)
def test_degenerate_stations_are_flagged_with_nan_outputs(method, stations):
    assert int(truth.solve(stations, [1.0, 2.0, 3.0]).status) == Status.DEGENERATE_STATIONS
    sol = roundoff.trilaterate(stations, [1.0, 2.0, 3.0], method=method)
    assert int(sol.status) == Status.DEGENERATE_STATIONS
    assert np.isnan(sol.upper).all() and np.isnan(sol.lower).all()


@pytest.mark.parametrize("method", METHODS)
def test_bad_cases_in_a_batch_leave_the_others_untouched(method):
    rng = np.random.default_rng(3)
    st = np.tile(STATIONS, (8, 1, 1)) + rng.uniform(-0.1, 0.1, (8, 3, 3))
    pt = rng.uniform(0, 1, (8, 3)) + [0, 0, 1]
    rg = np.linalg.norm(st - pt[:, None], axis=2)
    clean = roundoff.trilaterate(st, rg, method=method)
    bad_st, bad_rg = st.copy(), rg.copy()
    bad_st[1, 0, 0] = np.nan
    bad_rg[3, 2] = np.inf
    bad_rg[5, 1] = -1.0
    bad_st[6, 1] = bad_st[6, 0]  # coincident stations
    sol = roundoff.trilaterate(bad_st, bad_rg, method=method)
    expect = {
        1: Status.INVALID_INPUT,
        3: Status.INVALID_INPUT,
        5: Status.INVALID_INPUT,
        6: Status.DEGENERATE_STATIONS,
    }
    for i in range(8):
        if i in expect:
            assert sol.status[i] == expect[i]
            assert np.isnan(sol.upper[i]).all()
        else:
            assert sol.status[i] == Status.OK
            # Exactness is the point: other cases are computed identically.
            np.testing.assert_array_equal(sol.upper[i], clean.upper[i])
            np.testing.assert_array_equal(sol.lower[i], clean.lower[i])


# Evaluations whose 4th or 6th powers overflow float32 at lengths ~1e12 (frame squares
# only; stable scales every length by a power of two first).
POWER_OVERFLOW = ["naive", "formula12", "manolakis", "kahan", "numpy_det"]


@pytest.mark.parametrize("method", METHODS)
def test_float32_overflow_is_flagged_or_the_answer_is_right(method):
    st = STATIONS * 1e12
    rg = np.array([4.0, 5.0, 6.0]) * 1e12
    sol = roundoff.trilaterate(st, rg, method=method, dtype="float32")
    if method in POWER_OVERFLOW:
        assert int(sol.status) == Status.OVERFLOW
    if int(sol.status) & Status.OVERFLOW:
        assert np.isnan(sol.upper).all() and np.isnan(sol.lower).all()
    else:
        # frame squares lengths only: 1e24 fits in float32, and it must then be right —
        # within the same few dozen units of u·S as on any well-shaped case.
        from roundoff import metrics

        ref = truth.solve(st, rg, dtype="float32")
        assert float(metrics.error_in_units(sol, ref, st.astype(np.float32))) <= 48
    ok = roundoff.trilaterate(st, rg, method=method, dtype="float64")
    assert int(ok.status) == Status.OK


def test_input_beyond_float32_range_is_overflow_not_invalid():
    sol = roundoff.trilaterate(STATIONS * 1e39, [1, 2, 3], dtype="float32")
    assert int(sol.status) == Status.OVERFLOW
    assert int(truth.solve(STATIONS * 1e39, [1, 2, 3], dtype="float32").status) == Status.OVERFLOW


@pytest.mark.parametrize(
    ("stations", "ranges", "word"),
    [
        (np.zeros((3, 2)), np.zeros(3), "stations"),
        (np.zeros(9), np.zeros(3), "stations"),
        (np.zeros((3, 3)), np.zeros(2), "ranges"),
        (np.zeros((4, 3, 3)), np.zeros((5, 3)), "batch shapes"),
    ],
)
def test_malformed_shapes_raise_value_error_naming_the_argument(stations, ranges, word):
    with pytest.raises(ValueError, match=word):
        roundoff.trilaterate(stations, ranges)


@pytest.mark.parametrize(
    ("stations", "ranges", "word"),
    [
        ([["a", "b", "c"]] * 3, [1, 2, 3], "stations"),
        (STATIONS, np.array([1, 2, 3], dtype=complex), "ranges"),
        (STATIONS.astype(bool), [1, 2, 3], "stations"),
    ],
)
def test_non_real_input_raises_type_error(stations, ranges, word):
    with pytest.raises(TypeError, match=word):
        roundoff.trilaterate(stations, ranges)


def test_bad_method_and_dtype_are_named():
    with pytest.raises(ValueError, match="unknown method"):
        roundoff.trilaterate(STATIONS, [4, 5, 7], method="nope")
    with pytest.raises(ValueError, match="dtype"):
        roundoff.trilaterate(STATIONS, [4, 5, 7], dtype="float16")
    with pytest.raises(ValueError, match="compute_dtype"):
        roundoff.trilaterate(STATIONS, [4, 5, 7], compute_dtype="int32")


def test_batch_shapes_broadcast_and_are_kept():
    rg = np.full((2, 5, 3), 4.0) + np.arange(3)
    sol = roundoff.trilaterate(STATIONS, rg)
    assert sol.upper.shape == (2, 5, 3) and sol.status.shape == (2, 5)
    one = roundoff.trilaterate(STATIONS, rg[0, 0])
    assert one.upper.shape == (3,) and one.status.shape == ()
    np.testing.assert_array_equal(sol.upper[1, 4], one.upper)


def test_solution_says_what_produced_it():
    sol = roundoff.trilaterate(
        STATIONS, [4, 5, 7], method="frame", dtype="float32", compute_dtype="float64"
    )
    assert sol.method == "frame"
    assert sol.dtype == np.float32 and sol.compute_dtype == np.float64
    assert sol.precision == "mixed"


def test_branch_convention_upper_is_on_the_side_of_v1_cross_v2():
    st = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])  # v1 × v2 = +z
    rg = np.linalg.norm(st - [0.2, 0.3, 0.5], axis=1)
    for m in METHODS:
        sol = roundoff.trilaterate(st, rg, method=m)
        assert sol.upper[2] > 0 > sol.lower[2], m
        assert np.allclose(sol.upper, [0.2, 0.3, 0.5], atol=1e-14)


def test_large_batches_are_chunked_consistently():
    rng = np.random.default_rng(11)
    n = 40_000  # more than one chunk
    st = rng.uniform(-1, 1, (n, 3, 3))
    rg = rng.uniform(1, 2, (n, 3))
    whole = roundoff.trilaterate(st, rg, method="formula12")
    part = roundoff.trilaterate(st[-100:], rg[-100:], method="formula12")
    np.testing.assert_array_equal(whole.upper[-100:], part.upper)
    np.testing.assert_array_equal(whole.status[-100:], part.status)


def test_lengths_too_small_for_an_evaluation_are_flagged_underflow():
    # Lengths 2⁻¹¹ in float32: Kahan's degree-12 product is below float32's normal
    # range, while frame's squares are fine.
    st = np.array([[0.0, 0, 0], [2.0**-11, 0, 0], [2.0**-12, 2.0**-11, 0]])
    pt = np.array([2.0**-13, 2.0**-13, 2.0**-12])
    rg = np.linalg.norm(st - pt, axis=1)
    k = roundoff.trilaterate(st, rg, method="kahan", dtype="float32")
    assert int(k.status) == Status.UNDERFLOW and np.isnan(k.upper).all()
    f = roundoff.trilaterate(st, rg, method="frame", dtype="float32")
    assert int(f.status) == Status.OK
    assert np.allclose(f.upper, pt, rtol=0, atol=1e-9)
    assert int(roundoff.trilaterate(st, rg, method="kahan", dtype="float64").status) == Status.OK


def test_lsq_linear_starts_at_the_minimum_norm_linearized_point():
    """lsq_linear starts where numpy.linalg.lstsq on the differenced sphere equations
    would: the point of their solution line nearest the origin. Off the stations' plane
    it finds the intersection on the origin's side; with the origin in the plane the
    start is the foot point, the iteration never leaves the plane, and it says so."""
    pytest.importorskip("scipy")
    from roundoff.methods import lsq

    assert roundoff.get_method("lsq_linear").expensive
    st = np.array([[0.0, 0, 5], [4, 0, 5], [0, 4, 5]])  # the origin 5 below their plane
    r = np.sqrt([8.0 + 36, 8 + 36, 8 + 36])  # the point (2, 2, -1): 6 below the plane
    nrm = np.cross(st[1] - st[0], st[2] - st[0])
    start = lsq._linearized(st, r, nrm, float(nrm @ nrm))
    # The solution line is x = y = 2; its point nearest the origin is (2, 2, 0).
    np.testing.assert_allclose(start, [2.0, 2.0, 0.0], atol=1e-12)
    sol = roundoff.trilaterate(st, r, method="lsq_linear")
    assert int(sol.status) == Status.OK
    assert np.allclose(sol.upper, [2, 2, 11], atol=1e-9)
    assert np.allclose(sol.lower, [2, 2, -1], atol=1e-9)
    flat = roundoff.trilaterate(st - [0, 0, 5], r, method="lsq_linear")
    assert int(flat.status) == Status.NOT_CONVERGED  # started in the plane, stays there
    assert int(roundoff.trilaterate(st - [0, 0, 5], r, method="lsq").status) == Status.OK


def test_lsq_baseline_starts_off_the_plane_and_finds_both_branches():
    """lsq starts from the centroid lifted along the plane's normal (from the centroid
    itself, in the base plane, the gradient has no normal component and MINPACK would
    stay there): it finds the intersection, and its mirror is the other branch."""
    pytest.importorskip("scipy")
    assert "lsq" in roundoff.method_names() and "lsq" not in METHODS
    assert roundoff.get_method("lsq").expensive
    st = np.array([[0.0, 0, 0], [4, 0, 0], [0, 4, 0]])
    sol = roundoff.trilaterate(st, [3.0, 3.0, 3.0], method="lsq")  # exact answer (2, 2, ±1)
    assert int(sol.status) == Status.OK
    assert np.allclose(sol.upper, [2, 2, 1], atol=1e-9)
    assert np.allclose(sol.lower, [2, 2, -1], atol=1e-9)
    # Inconsistent ranges (spheres that do not meet): the least-squares point is no
    # intersection, and lsq says so.
    far = roundoff.trilaterate(st, [1.0, 1.0, 1.0], method="lsq")
    assert int(far.status) == Status.NOT_CONVERGED
    # Started off the plane by the problem itself (a tangent case), it solves it.
    ok = roundoff.trilaterate(STATIONS, [4.0, 5.0, 7.0], method="lsq")
    assert int(ok.status) == Status.OK
    assert np.allclose(ok.upper, [0, 4, 0], atol=1e-6)
