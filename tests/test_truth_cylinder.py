"""The fixed-point Newton about a nearly straight station set (roundoff.truth.cylinder):
the points it hands to the certification are stationary to its tolerance, checked in
mpmath at 400 bits independently of its code, and it declines what it cannot start."""

from __future__ import annotations

import dataclasses

import mpmath
import numpy as np
import pytest

from roundoff.cases.multistation import load_multi_families
from roundoff.truth import cylinder, valley
from roundoff.truth.solver import DEFAULT_PREC
from tests.test_truth_valley import _certified_in_mpmath


def _case(thin: float, n: int, seed: int = 2718) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One nearly collinear case and the lowest of its ring-search points."""
    fam = dataclasses.replace(
        load_multi_families()["m_near_collinear"], seed=seed, stations=(n,), values=(thin,)
    )
    b = fam.generate("float64", n, 0, count=1)
    st, rg = b.stations[0], b.ranges[0]
    pts, vals = valley.ring_search(st[None], rg[None], b.point[:1])
    return st, rg, pts[0, int(np.argmin(vals[0]))]


@pytest.mark.parametrize(("thin", "n"), [(1e-9, 5), (1e-6, 8), (1e-3, 4)])
def test_the_point_is_stationary_to_the_tolerance_and_a_strict_minimum(thin: float, n: int) -> None:
    st, rg, start = _case(thin, n)
    x = cylinder.minimize(st, rg, start, DEFAULT_PREC)
    assert x is not None
    grad, lowest = _certified_in_mpmath(st, rg, x)
    # Asked for within 2^-(prec+8) of the stationary point; the gradient there is that
    # times the largest curvature (a few units): far below float64's 2^-53.
    assert grad < 2.0 ** -(DEFAULT_PREC - 8)
    assert lowest > 0


def test_a_start_on_a_station_or_on_the_line_is_declined_not_raised() -> None:
    st, rg, _ = _case(0.1, 6)
    c = st.mean(axis=0)
    axis = np.linalg.svd(st - c)[2][0]
    rel = st - c
    radius = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    far = int(np.argmax(radius))
    assert radius[far] > 1e-3 * np.linalg.norm(rel, axis=1).max()  # off the line
    # On a station the distance to it is zero: no step can be formed there.
    assert cylinder.minimize(st, rg, st[far].copy(), DEFAULT_PREC) is None
    assert cylinder.minimize(st, rg, c, DEFAULT_PREC) is None  # on the line


def test_the_radius_floor_is_relative_to_the_stations_size(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    st, rg, start = _case(1e-6, 6)
    x = cylinder.minimize(st, rg, start, DEFAULT_PREC)
    assert x is not None
    p = np.array([float(v) for v in x])
    c = st.mean(axis=0)
    axis = np.linalg.svd(st - c)[2][0]
    rel = p - c
    radius = np.linalg.norm(rel - (rel @ axis) * axis)
    size = np.linalg.norm(st - c, axis=1).max()
    # Starting at the minimizer: declined when the floor is just above its radius, taken
    # (and converged at once) when just below.
    monkeypatch.setattr(cylinder, "MIN_RADIUS", 1.05 * radius / size)
    assert cylinder.minimize(st, rg, p, DEFAULT_PREC) is None
    monkeypatch.setattr(cylinder, "MIN_RADIUS", 0.95 * radius / size)
    again = cylinder.minimize(st, rg, p, DEFAULT_PREC)
    assert again is not None
    with mpmath.workprec(300):
        assert max(abs(a - b) for a, b in zip(again, x, strict=True)) < 2.0**-150 * size


def test_fixed_keeps_the_sign_and_floors() -> None:
    assert cylinder.fixed(mpmath.mpf(-1.5), 4) == -24
    assert cylinder.fixed(mpmath.mpf("-0.3"), 4) == -5  # ⌊−4.8⌋
    with mpmath.workprec(300):
        wide = mpmath.mpf(2) ** 250 + 1
    assert cylinder.fixed(wide, 0) == 2**250 + 1
