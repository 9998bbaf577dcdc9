"""Named intermediates: the culprit shows where it is known."""

from __future__ import annotations

import numpy as np
import pytest

from roundoff import metrics, trace, truth
from roundoff.cli import main

# A needle: p2 is 1e-7 away from the line p1 p3.
NEEDLE = np.array([[0.0, 0, 0], [1, 1e-7, 0], [2, 0, 0]])


def _lost(stations, ranges, method, dtype="float64"):
    ref = truth.solve(stations, ranges, dtype=dtype)
    traced = trace.trace(stations, ranges, method=method, dtype=dtype)
    S = metrics.coordinate_scale(np.asarray(stations, dtype=dtype), ref)
    lost = trace.bits_lost(traced, trace.exact_intermediates(ref), dtype, scale=S)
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
    assert float(d3.split("bits lost")[1]) > 30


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


def test_attribution_refuses_methods_without_these_intermediates():
    with pytest.raises(ValueError, match="does not expose"):
        trace.attribution(NEEDLE, [1.0, 1.0, 1.0], method="frame")
