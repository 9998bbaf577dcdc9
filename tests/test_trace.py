"""Named intermediates: the culprit shows where it is known."""

from __future__ import annotations

import numpy as np
import pytest

import roundoff
from roundoff import metrics, truth
from roundoff.cli import main
from roundoff.localize import trace

# A needle: p2 is 1e-7 away from the line p1 p3.
NEEDLE = np.array([[0.0, 0, 0], [1, 1e-7, 0], [2, 0, 0]])


def _lost(stations, ranges, method, dtype="float64"):
    ref = truth.solve(stations, ranges, dtype=dtype)
    traced = trace.trace(stations, ranges, method=method, dtype=dtype)
    S = metrics.coordinate_scale(np.asarray(stations, dtype=dtype), ref)
    lost = trace.intermediate_bits_lost(traced, trace.exact_intermediates(ref), dtype, scale=S)
    return {k: np.atleast_1d(v) for k, v in lost.items()}


def test_naive_D3_is_the_culprit_on_a_needle():
    rg = np.linalg.norm(NEEDLE - [0.7, 0.4, 0.9], axis=1)
    naive = _lost(NEEDLE, rg, "naive")
    f12 = _lost(NEEDLE, rg, "formula12")
    assert naive["D3"][0] > 30  # the bordered-determinant expansion cancels
    assert f12["D3"][0] < 2  # |v1 × v2|² from the coordinates does not
    assert naive["foot"][0] > 20 and f12["foot"][0] < naive["foot"][0]


def test_identity_8_is_the_culprit_near_a_station_line():
    # Foot point 1e-6 from the line p1 p2 (B2 ≈ 0), point well above the plane.
    st = np.array([[0.0, 0, 0], [4, 0, 0], [1, 3, 0]])
    rg = np.linalg.norm(st - [2.0, 1e-6, 1.5], axis=1)
    kahan = _lost(st, rg, "kahan")
    f12 = _lost(st, rg, "formula12")
    assert kahan["B2"][0] > 15  # sqrt of a cancelling difference
    assert f12["B2"][0] < kahan["B2"][0] - 10
    assert kahan["D124"][0] < 3 and kahan["D3"][0] < 3  # the areas themselves are fine


@pytest.mark.parametrize("method", ["manolakis", "frame", "stable", "compensated"])
def test_every_method_traces_foot_and_height(method):
    rg = np.linalg.norm(NEEDLE - [0.7, 0.4, 0.9], axis=1)
    traced = trace.trace(NEEDLE, rg, method=method)
    assert {"foot", "height"} <= set(traced)
    assert traced["foot"].shape == (3,) and traced["height"].shape == ()
    # The traced parts are the answer's own: foot ± height·normal gives both branches back,
    # and for backward-stable methods they lie within κ u S of the exact ones.
    sol = roundoff.trilaterate(NEEDLE, rg, method=method)
    np.testing.assert_allclose(
        traced["foot"] + traced["height"] * traced["normal"], sol.upper, rtol=0, atol=1e-12
    )
    if method in ("stable", "compensated"):  # backward stable: within 16 κ u S
        ref = truth.solve(NEEDLE, rg)
        ex = ref.intermediates
        bound = 16 * float(metrics.condition_number(NEEDLE, rg, ref)) * 2.0**-53 * 2
        assert abs(float(traced["height"]) - float(ex["height"])) < bound
        assert np.max(np.abs(traced["foot"] - ex["foot"])) < bound


def test_solve_trace_prints_intermediates_with_errors(capsys):
    assert (
        main(
            [
                "solve",
                "--stations",
                "0,0,0,1,1e-7,0,2,0,0",
                "--ranges",
                "1.2,0.9,1.3",
                "--method",
                "naive",
                "--trace",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    d3 = next(line for line in out.splitlines() if line.strip().startswith("D3"))
    lost = float(d3.split("bits lost")[1].split()[0])
    recovered = float(d3.split("recovers")[1].split()[0])
    # D3 of the determinant expansion is far off on a needle, and fixing it pays.
    assert lost > 30 and recovered > 15


def test_attribution_names_identity_8_near_a_station_line():
    st = np.array([[0.0, 0, 0], [4, 0, 0], [1, 3, 0]])
    rg = np.linalg.norm(st - [2.0, 1e-6, 1.5], axis=1)
    shares = {
        k: float(np.asarray(v).reshape(-1)[0])
        for k, v in trace.attribution(st, rg, method="kahan").items()
    }
    # Replacing B2 by its exact value removes (nearly) all of kahan's error; nothing else does.
    assert shares["B2"] > 0.9
    assert all(abs(shares[k]) < 0.2 for k in ("D3", "D4", "B1"))


def test_every_method_is_attributed_over_foot_height_and_normal():
    # Near the base plane the height is the whole story, whichever evaluation.
    st = np.array([[0.0, 0, 0], [4, 0, 0], [1, 3, 0]])
    rg = np.linalg.norm(st - [1.5, 1.0, 1e-7], axis=1)
    for method in ("frame", "stable", "manolakis"):
        shares = trace.attribution(st, rg, method=method)
        assert set(shares) == {"foot", "height", "normal"}
        loc = trace.localize(st, rg, method=method)
        assert float(loc.e_u) > 2**10  # the loss is real
        assert float(shares["height"]) > 0.99
        assert abs(float(shares["foot"])) < 0.1
        assert float(loc.recovered("height")) > float(np.log2(loc.e_u)) - 2


@pytest.mark.parametrize("method", ["naive", "formula12", "kahan", "numpy_det"])
def test_D4_is_the_culprit_near_the_base_plane(method):
    st = np.array([[0.0, 0, 0], [4, 0, 0], [1, 3, 0]])
    rg = np.linalg.norm(st - [1.5, 1.0, 1e-7], axis=1)
    loc = trace.localize(st, rg, method=method)
    assert float(loc.e_u) > 2**10
    assert float(loc.share("D4")) > 0.99
    for other in ("D3", "B1", "B2"):
        assert abs(float(loc.share(other))) < 0.1


def test_naive_D3_is_the_culprit_on_a_needle_without_real_solution():
    # Ranges of the CLI test: the spheres miss (NO_REAL_SOLUTION), the answer is the foot
    # point p1 + (-B1 v1 + B2 v2) / D3, and naive's D3 (a bordered 4x4 expansion of a
    # tiny area) is the one quantity whose fixing pays.
    st = NEEDLE
    rg = np.array([1.2, 0.9, 1.3])
    naive = trace.localize(st, rg, method="naive")
    assert float(naive.bits["D3"]) > 30
    d3 = float(naive.recovered("D3"))
    assert d3 > 15
    assert all(d3 > float(naive.recovered(k)) + 10 for k in ("D4", "B1", "B2"))
    f12 = trace.localize(st, rg, method="formula12")
    assert float(f12.bits["D3"]) < 2 and abs(float(f12.recovered("D3"))) < 1


def test_correlated_errors_need_all_four_quantities_at_once():
    # A needle with a real solution: naive's D3, D4, B1, B2 all lose > 20 bits, but
    # their errors are correlated: fixing any one alone recovers almost nothing,
    # fixing all four recovers more than 20 bits.
    rg = np.linalg.norm(NEEDLE - [0.7, 0.4, 0.9], axis=1)
    loc = trace.localize(NEEDLE, rg, method="naive")
    assert float(np.log2(loc.e_u)) > 40
    assert all(float(loc.bits[k]) > 20 for k in ("D3", "D4", "B1", "B2"))
    assert all(float(loc.recovered(k)) < 3 for k in ("D3", "D4", "B1", "B2", "B1+B2"))
    assert float(loc.recovered("CM")) > 20


def test_identity_8_pair_and_the_stable_method_on_a_needle():
    rg = np.linalg.norm(NEEDLE - [0.7, 0.4, 0.9], axis=1)
    # stable: backward stable, so its loss is the problem's; no part alone holds it.
    loc = trace.localize(NEEDLE, rg, method="stable")
    assert float(loc.e_u) > 2**15
    assert all(float(loc.recovered(k)) < 3 for k in ("foot", "height", "normal"))


@pytest.mark.parametrize("dtype, compute", [("float32", None), ("float32", "float64")])
def test_localization_runs_in_the_working_precision(dtype, compute):
    # finish() raises TypeError if a re-assembled answer left the compute dtype.
    st = np.array([[0.0, 0, 0], [4, 0, 0], [1, 3, 0]])
    rg = np.linalg.norm(st - [2.0, 1e-3, 1.5], axis=1).astype(np.float32).astype(np.float64)
    loc32 = trace.localize(st, rg, method="kahan", dtype=dtype, compute_dtype=compute)
    traced = trace.trace(st, rg, method="kahan", dtype=dtype, compute_dtype=compute)
    assert traced["B2"].dtype == np.dtype(compute or dtype)
    traced64 = trace.trace(st, rg, method="kahan", dtype="float64")
    loc64 = trace.localize(st, rg, method="kahan", dtype="float64")
    assert set(loc32.fixed) == set(loc64.fixed)
    # B2 by identity (8) on the same (float32-representable) data: float32 rounding
    # shows far above float64's, unless the compute dtype is float64.
    rel = abs(float(traced["B2"]) - float(traced64["B2"])) / abs(float(traced64["B2"]))
    assert (rel > 2**-40) == (compute is None)


def test_no_answer_cases_are_nan_not_numbers():
    st = np.array([[[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0.0, 0, 0], [4, 0, 0], [1, 3, 0]]])
    rg = np.array([[1.0, 1.0, 1.0], [2.5, 2.5, 2.5]])
    loc = trace.localize(st, rg, method="formula12")
    assert np.isnan(loc.e_u[0]) and np.isfinite(loc.e_u[1])
    for k, v in loc.fixed.items():
        assert np.isnan(v[0]), k
        assert np.isfinite(v[1]), k


@pytest.mark.parametrize("method", ["naive", "formula12", "kahan", "numpy_det"])
def test_formula_12_reassembly_reproduces_the_method_bit_for_bit(method):
    # What localize replaces in is the method's own answer: with nothing replaced, the
    # re-assembly from the traced D3, D4, B1, B2 (and kahan's 6V) is the same answer.
    from roundoff import cases, trilaterate
    from roundoff.methods._common import assemble_formula12, cross, split
    from roundoff.methods.registry import tracer

    b = cases.load_families()["needle"].generate_block("float64", 6, 0, 64)
    q = tracer(method)(b.stations, b.ranges)
    p1, p2, p3, _ = split(b.stations, b.ranges)
    v1, v2 = p2 - p1, p3 - p1
    out = assemble_formula12(
        p1, v1, v2, cross(v1, v2), q["D3"], q["B1"], q["B2"], q["D4"], q.get("sqrt_D4")
    )
    sol = trilaterate(b.stations, b.ranges, method=method)
    ok = sol.status == 0
    assert ok.sum() > 32
    assert np.array_equal(out.upper[ok], sol.upper[ok])  # exactness is the point
    assert np.array_equal(out.lower[ok], sol.lower[ok])
