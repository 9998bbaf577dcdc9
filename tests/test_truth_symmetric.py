"""Beck's hard case off a plane: mirror-symmetric stations with pairwise equal ranges
(issue 25: the truth gave no answer in 24 of 50 such sets, squared objective, and 29 of
50, range objective)."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from roundoff import Status
from roundoff.truth import multilaterate as exact


def symmetric_set(rng: np.random.Generator, pairs: int, half: float, noise: float) -> tuple:
    """Stations in mirror pairs (x, y, 2 ± half), each pair's two ranges equal (the mean
    of the pair's noisy distances): the objective is exactly symmetric in z = 2."""
    xy = rng.uniform(0, 10, (pairs, 2))
    top = np.column_stack([xy, np.full(pairs, 2 + half)])
    bottom = np.column_stack([xy, np.full(pairs, 2 - half)])
    st = np.concatenate([top, bottom])
    p = np.array([rng.uniform(2, 8), rng.uniform(2, 8), rng.uniform(0.5, 3.5)])
    d = np.sqrt(((st - p) ** 2).sum(axis=1)) * (1 + noise * rng.standard_normal(2 * pairs))
    r = (d[:pairs] + d[pairs:]) / 2
    return st, np.concatenate([r, r])


def _residuals(x: np.ndarray, st: np.ndarray, rg: np.ndarray) -> np.ndarray:
    return ((x - st) ** 2).sum(axis=1) - rg**2


def _squared_gradient(st: np.ndarray, rg: np.ndarray, x: list) -> float:
    with mpmath.workprec(300):
        g = [mpmath.mpf(0)] * 3
        for a, r in zip(st, rg, strict=True):
            d = [x[i] - mpmath.mpf(float(a[i])) for i in range(3)]
            res = sum(c * c for c in d) - mpmath.mpf(float(r)) ** 2
            for i in range(3):
                g[i] += 4 * res * d[i]
        scale = max(mpmath.mpf(float(r)) for r in rg) ** 3
        return float(max(abs(c) for c in g) / scale)


@pytest.mark.parametrize("half", [0.05, 0.0625, 0.03125])
@pytest.mark.parametrize("seed", [3, 4])
def test_symmetric_sets_have_both_minimizers_and_they_are_global(seed, half):
    from scipy.optimize import least_squares

    rng = np.random.default_rng(seed)
    pairs_found = 0
    for pairs in (3, 4, 6, 3, 4, 6):
        st, rg = symmetric_set(rng, pairs, half, 1e-3)
        tr = exact(st[None], rg[None], objective="squared")
        assert tr.status[0] == 0
        (up, _), (lo, _) = tr.to_float64_pair()
        up, lo = up[0], lo[0]
        # Either one minimizer on the plane of symmetry z = 2, or a mirror pair about it.
        np.testing.assert_allclose(up[:2], lo[:2], rtol=0, atol=1e-12)
        assert abs((up[2] + lo[2]) / 2 - 2) < 1e-12
        pairs_found += abs(up[2] - lo[2]) > 1e-6
        for branch in (tr.upper[0], tr.lower[0]):
            assert _squared_gradient(st, rg, list(branch)) < 2.0**-150

        starts = rng.uniform(-5, 15, (20, 3))
        best = min(least_squares(_residuals, x0, args=(st, rg)).cost * 2 for x0 in starts)
        for x in (up, lo):
            assert float((_residuals(x, st, rg) ** 2).sum()) <= best * (1 + 1e-9) + 1e-20
    assert pairs_found >= 1  # the hard case itself was exercised


def test_the_range_truth_answers_symmetric_sets_too():
    rng = np.random.default_rng(9)
    for pairs in (3, 4, 5, 8):
        st, rg = symmetric_set(rng, pairs, 0.05, 1e-3)
        tr = exact(st[None], rg[None], objective="range")
        assert not (np.asarray(tr.status) & int(Status.NOT_CONVERGED)).any()


def test_a_set_that_is_not_exactly_symmetric_is_not_taken_for_the_hard_case():
    """One range 1e-10 off its pair's: the ordinary (non-hard) case, one minimizer."""
    rng = np.random.default_rng(5)
    st, rg = symmetric_set(rng, 4, 0.05, 1e-3)
    rg[0] *= 1 + 1e-10
    tr = exact(st[None], rg[None], objective="squared")
    assert tr.status[0] == 0
    up, lo = tr.to_float64()
    np.testing.assert_array_equal(up, lo)


def test_the_range_truth_gives_both_mirror_minimizers_of_an_exactly_symmetric_set():
    rng = np.random.default_rng(9)
    found = 0
    for pairs in (3, 4, 5, 8, 4, 6):
        st, rg = symmetric_set(rng, pairs, 0.05, 1e-3)
        tr = exact(st[None], rg[None], objective="range")
        assert tr.status[0] == 0
        up, lo = (b[0] for b in tr.to_float64())
        assert abs((up[2] + lo[2]) / 2 - 2) < 1e-12  # a mirror pair about z = 2, or one point on it
        np.testing.assert_allclose(up[:2], lo[:2], rtol=0, atol=1e-12)
        if abs(up[2] - lo[2]) > 1e-6:
            found += 1
            assert up[2] > lo[2]  # upper on the side of the squared truth's upper
            for branch in (tr.upper[0], tr.lower[0]):
                with mpmath.workprec(300):
                    g = [mpmath.mpf(0)] * 3
                    for a, r in zip(st, rg, strict=True):
                        dv = [branch[i] - mpmath.mpf(float(a[i])) for i in range(3)]
                        dist = mpmath.sqrt(sum(c * c for c in dv))
                        for i in range(3):
                            g[i] += 2 * (dist - mpmath.mpf(float(r))) * dv[i] / dist
                    assert max(abs(c) for c in g) < mpmath.mpf(2) ** -150
    assert found >= 1
    # Broken by 1e-10 in one range: one minimizer.
    st, rg = symmetric_set(rng, 4, 0.05, 1e-3)
    rg[0] *= 1 + 1e-10
    up, lo = exact(st[None], rg[None], objective="range").to_float64()
    np.testing.assert_array_equal(up, lo)
