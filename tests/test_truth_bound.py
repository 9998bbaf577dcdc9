"""The rigorous lower bound on the range objective (roundoff.truth.bound): its interval
enclosures contain the exact objective, it confirms the range truth's minimum as the
global one, it never confirms a higher local minimum, and its gap is pinned."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from roundoff.cases.multistation import load_multi_families
from roundoff.truth import multistation as truth
from roundoff.truth.bound import (
    GAP_REL,
    confirmation_gap,
    lower_bounds,
    objective_bounds,
    range_lower_bound,
    range_lower_bounds,
)

FAMILIES = load_multi_families()


def _exact(a: np.ndarray, r: np.ndarray, p: np.ndarray) -> mpmath.mpf:
    """Σ(‖p − aᵢ‖ − rᵢ)² of float64 inputs, at 300 bits (exact to far below a ulp)."""
    with mpmath.workprec(300):
        total = mpmath.mpf(0)
        for ai, ri in zip(a, r, strict=True):
            d2 = sum((mpmath.mpf(float(p[k])) - mpmath.mpf(float(ai[k]))) ** 2 for k in range(3))
            total += (mpmath.sqrt(d2) - mpmath.mpf(float(ri))) ** 2
        return total


@pytest.mark.parametrize("scale", [1e-150, 1e-3, 1.0, 1e4, 1e150])
def test_the_enclosures_contain_the_exact_objective_at_every_point_of_the_box(scale):
    rng = np.random.default_rng(int(np.log10(scale)) + 200)
    for _ in range(6):
        n = int(rng.integers(3, 9))
        a = rng.uniform(-1, 1, (n, 3)) * scale
        r = rng.uniform(0, 2, n) * scale
        centre = rng.uniform(-1.5, 1.5, (1, 3)) * scale
        half = rng.uniform(0, 0.5, (1, 3)) * scale
        half[0, 0] = 0.0 if rng.random() < 0.2 else half[0, 0]  # a flat box too
        lo, hi = centre - half, centre + half
        if rng.random() < 0.3:
            lo, hi = np.minimum(lo, a[:1]), np.maximum(hi, a[:1])  # a station inside
        f_lo, f_hi = objective_bounds(lo, hi, a, r)
        lb = lower_bounds(lo, hi, a, r)
        for p in [lo[0], hi[0], *rng.uniform(lo[0], hi[0], (8, 3))]:
            f = _exact(a, r, p)
            assert f_lo[0] <= f <= f_hi[0] and lb[0] <= f, (p, f, f_lo, f_hi, lb)
        pt_lo, pt_hi = objective_bounds(centre, centre, a, r)
        assert pt_lo[0] <= _exact(a, r, centre[0]) <= pt_hi[0]


def _mirror_minimum(a: np.ndarray, r: np.ndarray, x: np.ndarray) -> np.ndarray | None:
    """The certified local minimum Newton reaches from x mirrored in the stations' plane."""
    c = a.mean(axis=0)
    normal = np.linalg.svd(a - c)[2][2]
    mirror = x - 2 * np.dot(x - c, normal) * normal
    (hi, _), ok = truth.nearest_local_minimum(a[None], r[None], mirror[None])
    return hi[0] if ok[0] and np.linalg.norm(hi[0] - x) > 1e-6 else None


def test_the_truths_minimum_is_confirmed_and_a_higher_local_minimum_never_is():
    """Anchors on a ceiling, one lowered by 1e-3 of the room: the data tell the sides
    apart, the mirror side holds a second, higher local minimum."""
    b = FAMILIES["m_lowered_anchor"].generate("float64", 6, 2, count=3)
    up, _ = truth.multilaterate(b.stations, b.ranges, objective="range").to_float64()
    for a, r, x in zip(b.stations, b.ranges, up, strict=True):
        best = range_lower_bound(a, r, x)
        f_star = _exact(a, r, x)
        assert best.confirmed and best.lower <= f_star <= best.upper
        assert best.upper - best.lower <= 2 * GAP_REL * best.upper
        other = _mirror_minimum(a, r, x)
        assert other is not None and _exact(a, r, other) > f_star * (1 + 100 * GAP_REL)
        worse = range_lower_bound(a, r, other)
        assert not worse.confirmed and worse.lower <= f_star


def _point_above(a: np.ndarray, r: np.ndarray, x: np.ndarray, excess: float) -> np.ndarray:
    """x moved along the first axis until f exceeds f(x) by ``excess`` (relative)."""
    f0 = _exact(a, r, x)
    lo, hi = 0.0, 1.0
    for _ in range(70):
        t = 0.5 * (lo + hi)
        lo, hi = (t, hi) if _exact(a, r, x + [t, 0, 0]) - f0 < excess * f0 else (lo, t)
    return x + [lo, 0.0, 0.0]


def test_a_point_confirms_within_the_gap_and_not_beyond_it():
    """GAP_REL = 1e-8 pinned: f(point) = f*(1 + 7e-9) is confirmed (halving the gap
    would not), f*(1 + 1.5e-8) is not (doubling it would)."""
    assert GAP_REL == 1e-8
    b = FAMILIES["m_noise"].generate("float64", 6, 3, count=1)
    a, r = b.stations[0], b.ranges[0]
    x = truth.multilaterate(b.stations, b.ranges, objective="range").to_float64()[0][0]
    inside = range_lower_bound(a, r, _point_above(a, r, x, 7e-9))
    outside = range_lower_bound(a, r, _point_above(a, r, x, 1.5e-8))
    assert inside.confirmed and not outside.confirmed
    assert outside.lower <= _exact(a, r, x)


def test_float32_data_without_noise_confirm_at_float64_intervals_resolution():
    """Ranges rounded to float32 leave residuals of 1e-7 of the ranges, which float64
    intervals resolve only to a few u·s: GAP_FLOOR pinned — at 16 the truth's minimum is
    confirmed (at 8 it is not) and a point 1.1 gaps above it is not (at 32 it is)."""
    b = FAMILIES["m_noise"].generate("float32", 12, 0, count=1)
    a, r = b.stations[0], b.ranges[0].astype(np.float64)
    x = truth.multilaterate(b.stations, b.ranges, objective="range", dtype="float32")
    x = x.to_float64()[0][0]
    f_star = _exact(a, r, x)
    size = float(max(np.abs(a).max(), r.max()))
    # The gap at GAP_FLOOR = 16, written out: the floor, not the relative part, decides.
    floor = 16 * 2.0**-53 * size * np.sqrt(a.shape[0] * float(f_star))
    gap = 1e-8 * float(f_star) + floor + 2.0**-80 * size * size
    assert floor > 2e-8 * f_star
    assert confirmation_gap(float(f_star), size, a.shape[0]) == pytest.approx(gap, rel=1e-12)
    assert range_lower_bound(a, r, x).confirmed
    assert not range_lower_bound(a, r, _point_above(a, r, x, 1.1 * gap / f_star)).confirmed


def test_noise_free_ranges_confirm_at_once_and_bad_input_is_answered():
    b = FAMILIES["m_noise"].generate("float64", 6, 0, count=1)
    x = truth.multilaterate(b.stations, b.ranges, objective="range").to_float64()[0][0]
    res = range_lower_bound(b.stations[0], b.ranges[0], x)
    assert res.confirmed and res.levels == 0 and res.lower >= 0
    bad = b.ranges[0].copy()
    bad[1] = np.nan
    assert not range_lower_bound(b.stations[0], bad, x).confirmed
    with pytest.raises(ValueError, match="stations"):
        range_lower_bound(b.stations[0][:, :2], b.ranges[0], x)
    with pytest.raises(ValueError, match="stations"):
        range_lower_bound(np.zeros((0, 3)), np.zeros(0), x)
    assert range_lower_bounds(np.zeros((0, 4, 3)), np.zeros((0, 4)), np.zeros((0, 3))) == []


def test_the_reports_sample_confirms_where_it_can_and_says_where_it_cannot():
    """The coverage table's sample: noisy and noise-free rooms confirm; at thin = 1e-9
    (a flat valley metres long) the near-collinear family's minima do not."""
    from roundoff.report.bounds import bound_sample

    room = bound_sample("m_noise", "float64")
    assert room == {"family": "m_noise", "data": "float64", "tried": 4, "answered": 4,
                    "confirmed": 4}  # fmt: skip
    line = bound_sample("m_near_collinear", "float64")
    assert line["answered"] == 4 and line["confirmed"] == 2  # thin = 1e-9 at 4 and 12 stations
