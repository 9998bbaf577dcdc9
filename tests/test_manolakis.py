"""Manolakis' precomputed form: constants once, many range triples."""

from __future__ import annotations

import numpy as np
import pytest

import roundoff
from roundoff import Status

ST = np.array([[0.0, 0, 0], [5, 0, 0], [1, 4, 0.5]])


def _ranges(n, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-3, 3, (n, 3)) + [1, 1, 4]
    return pts, np.linalg.norm(ST - pts[:, None], axis=2)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_precomputed_solve_matches_the_registered_method(dtype):
    _, rg = _ranges(500)
    k = roundoff.precompute(ST, dtype=dtype)
    fast = k.solve(rg)
    slow = roundoff.trilaterate(
        np.broadcast_to(ST, (500, 3, 3)), rg, method="manolakis", dtype=dtype
    )
    assert fast.upper.dtype == np.dtype(dtype) and fast.method == "manolakis"
    # The same constants and the same per-fix arithmetic in another memory layout: the two
    # paths agree to a few ulps of the coordinates' magnitude (S ≈ 8), and both lie within
    # manolakis' generic bound (96 u S, README) of the exact answer.
    from roundoff import metrics, truth

    u = 2.0**-24 if dtype == "float32" else 2.0**-53
    S = 8.0
    assert np.max(np.abs(fast.upper - slow.upper)) <= 8 * u * S
    stations = np.broadcast_to(ST, (500, 3, 3)).astype(dtype)
    ref = truth.solve(stations, rg, dtype=dtype)
    assert np.max(metrics.error_in_units(fast, ref, stations)) <= 96


def test_precomputed_solve_flags_per_fix_problems():
    _, rg = _ranges(4)
    rg[1, 0] = np.nan
    rg[2] = [0.1, 0.1, 0.1]  # spheres do not meet
    sol = roundoff.precompute(ST).solve(rg)
    assert sol.status.tolist() == [
        Status.OK,
        Status.INVALID_INPUT,
        Status.NO_REAL_SOLUTION,
        Status.OK,
    ]
    assert np.isnan(sol.upper[1]).all()
    np.testing.assert_array_equal(sol.upper[2], sol.lower[2])


def test_degenerate_stations_flag_every_fix():
    k = roundoff.precompute([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    sol = k.solve(np.ones((3, 3)))
    assert (sol.status == Status.DEGENERATE_STATIONS).all()
    assert np.isnan(sol.upper).all()


def test_batch_of_station_triples_broadcasts_with_ranges():
    st = np.stack([ST, ST + 1.0])
    _, rg = _ranges(2)
    k = roundoff.precompute(st)
    sol = k.solve(rg[:, None, :])  # (2, 1, 3) against (2,): (2, 2)
    assert sol.upper.shape == (2, 2, 3)
    direct = roundoff.trilaterate(st[1], rg[0], method="manolakis")
    np.testing.assert_allclose(sol.upper[0, 1], direct.upper, rtol=0, atol=1e-12)
