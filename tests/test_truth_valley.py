"""The range truth in flat valleys: nearly collinear stations, where the minimizer sits
at the bottom of a ring about the stations' line (issue 25: the truth gave no answer in
89–97% of such cases at a thickness of 1e-9)."""

from __future__ import annotations

import dataclasses

import mpmath
import numpy as np
import pytest

from roundoff import Status
from roundoff.cases.multistation import load_multi_families
from roundoff.truth import multilaterate as exact
from roundoff.truth import valley


def _certified_in_mpmath(st: np.ndarray, rg: np.ndarray, x: list) -> tuple[float, float]:
    """(largest |gradient| relative to the ranges, smallest Hessian eigenvalue) of
    Σ(‖x − aᵢ‖ − rᵢ)² at x, in mpmath at 400 bits, independently of the truth's code."""
    with mpmath.workprec(400):
        H = mpmath.matrix(3, 3)
        g = [mpmath.mpf(0)] * 3
        for a, r in zip(st, rg, strict=True):
            d = [x[i] - mpmath.mpf(float(a[i])) for i in range(3)]
            dist = mpmath.sqrt(sum(v * v for v in d))
            res = dist - mpmath.mpf(float(r))
            for i in range(3):
                g[i] += 2 * res * d[i] / dist
                for j in range(3):
                    w = mpmath.mpf(float(r)) / dist
                    H[i, j] += 2 * (w * d[i] * d[j] / dist**2 + ((1 - w) if i == j else 0))
        eig = mpmath.eigsy(H)[0]
        scale = max(abs(mpmath.mpf(float(r))) for r in rg)
        return float(max(abs(v) for v in g) / scale), float(min(eig))


@pytest.mark.parametrize("dtype", ["float64", "float32"])
@pytest.mark.parametrize("thin", [1e-9, 1e-6, 1e-3])
@pytest.mark.parametrize("n", [4, 7])
def test_range_truth_answers_every_nearly_collinear_case_with_a_certified_minimizer(n, thin, dtype):
    # Another seed and a station count the family file does not list.
    fam = dataclasses.replace(
        load_multi_families()["m_near_collinear"], seed=424242, stations=(n,), values=(thin,)
    )
    b = fam.generate(dtype, n, 0, count=6)
    tr = exact(b.stations, b.ranges, objective="range", dtype=dtype)
    status = np.asarray(tr.status)
    # No case is left without an answer but the exactly collinear ones (float32 rounds
    # a thickness of 1e-9 away): those have a circle of minimizers, not one.
    assert not (status & int(Status.NOT_CONVERGED)).any(), status
    answered = np.flatnonzero(status == 0)
    assert answered.size or (thin == 1e-9 and dtype == "float32")
    for i in answered:
        grad, lowest = _certified_in_mpmath(b.stations[i], b.ranges[i], list(tr.upper[i]))
        assert grad < 2.0**-150
        assert lowest > 0  # a strict minimum, however flat (down to ~1e-12 here)


def test_a_flat_valley_is_answered_where_cartesian_newton_alone_gives_none(monkeypatch):
    """The same cases without the route about the line: the truth's older answer."""
    fam = dataclasses.replace(load_multi_families()["m_near_collinear"], seed=99)
    b = fam.generate("float64", 8, 0, count=8)  # thickness 1e-9
    with_valley = exact(b.stations, b.ranges, objective="range")
    monkeypatch.setattr(valley, "minimize", lambda *a: None)
    without = exact(b.stations, b.ranges, objective="range")
    lost = (np.asarray(without.status) & int(Status.NOT_CONVERGED)) != 0
    assert lost.sum() >= 4
    assert (np.asarray(with_valley.status)[lost] == 0).all()


def test_to_fixed_keeps_the_sign_and_floors():
    # mpmath's man_exp drops the sign, and mpmath.floor rounds wide numbers to 53 bits.
    assert valley.to_fixed(mpmath.mpf(-1.5), 0, 4) == -24
    assert valley.to_fixed(mpmath.mpf(1.5), 0, 4) == 24
    assert valley.to_fixed(mpmath.mpf("-0.3"), 0, 4) == -5  # ⌊−4.8⌋
    assert valley.to_fixed(mpmath.mpf(0), 3, 10) == 0
    with mpmath.workprec(300):
        wide = mpmath.mpf(2) ** 250 + 1
    assert valley.to_fixed(wide, 0, 0) == 2**250 + 1
    assert valley.to_fixed(mpmath.mpf(3), 1, 0) == 1  # unit 2^1: ⌊3/2⌋


def _range_cost(st: np.ndarray, rg: np.ndarray, x: np.ndarray) -> np.ndarray:
    return ((np.sqrt(((x[:, None, :] - st) ** 2).sum(axis=2)) - rg) ** 2).sum(axis=1)


def test_given_starts_are_certified_and_the_lowest_certified_minimum_wins(monkeypatch):
    """Issue 25: a solver once reached a lower certified minimum than the range truth's
    own starts. Every start given (the harness gives every range solver's answers) is
    refined and certified like the truth's own, and the lowest certified one wins.
    Shown on m_noise cases with a second minimum, the truth's own starts switched off."""
    from roundoff.truth import nearest_local_minimum, range_batch

    b = load_multi_families()["m_noise"].generate("float64", 6, 2, 300)
    up = exact(b.stations, b.ranges, objective="range").to_float64()[0]
    c = b.stations.mean(axis=1)
    normal = np.linalg.svd(b.stations - c[:, None])[2][:, -1]
    mirror = up - 2 * ((up - c) * normal).sum(axis=1)[:, None] * normal
    (other, _), found = nearest_local_minimum(b.stations, b.ranges, mirror)
    rows = np.flatnonzero(found & (np.linalg.norm(other - up, axis=1) > 1e-3))[:4]
    assert rows.size >= 1
    st, rg = b.stations[rows], b.ranges[rows]
    no_own = (0, [0, 0, 0], [0, 0, 0], 0)  # no squared minimizer: no start of its own
    monkeypatch.setattr(range_batch.squared, "squared_case", lambda *a: no_own)
    monkeypatch.setattr(range_batch, "_float_mirror", lambda *a: [])
    one = exact(st, rg, objective="range", starts=other[rows][:, None, :])
    assert (np.asarray(one.status) == 0).all()
    np.testing.assert_allclose(one.to_float64()[0], other[rows], rtol=0, atol=1e-9)
    both = exact(st, rg, objective="range", starts=np.stack([other[rows], up[rows]], axis=1))
    np.testing.assert_allclose(both.to_float64()[0], up[rows], rtol=0, atol=1e-9)
    assert (_range_cost(st, rg, up[rows]) < _range_cost(st, rg, other[rows])).all()
    none = exact(st, rg, objective="range")
    assert (np.asarray(none.status) & int(Status.NOT_CONVERGED)).all()


@pytest.mark.parametrize("family", ["m_near_collinear", "m_noise", "m_near_coplanar"])
def test_no_range_solver_beats_the_truth_the_sweep_measures_against(family):
    """In the harness the range truth starts from every range solver's answers: no
    solver's status-OK point has a lower objective than it (float64 rounding aside)."""
    from roundoff.harness import multi_truth as hm
    from roundoff.multi import get_multi_method, multi_method_names

    fam = dataclasses.replace(load_multi_families()[family], seed=31337)
    b = fam.generate("float64", fam.stations[0], 0, count=12)
    methods = [m for m in multi_method_names() if get_multi_method(m).objectives[0] == "range"]
    import roundoff

    solved = []
    for m in methods:
        sol = roundoff.multilaterate(b.stations, b.ranges, method=m)
        solved.append(("float64", m, get_multi_method(m), [len(b.ranges)], sol))
    tr = hm._range_truth(b, "float64", 0, [len(b.ranges)], solved)
    ok_t = np.asarray(tr.status) & int(Status.NOT_CONVERGED) == 0
    c_t = _range_cost(b.stations, b.ranges, tr.to_float64()[0])
    for _, m, _, _, sol in solved:
        ok = ok_t & (np.asarray(sol.status) == 0) & np.isfinite(sol.upper).all(axis=1)
        c_s = _range_cost(b.stations, b.ranges, np.asarray(sol.upper, dtype=np.float64))
        assert (c_t[ok] <= c_s[ok] * (1 + 1e-9) + 1e-24).all(), m


def test_a_cases_range_truth_does_not_depend_on_its_batch():
    """Each case's answer is a function of that case alone (its starts, their float
    stage, the valley route), whatever else its batch holds."""
    fam = dataclasses.replace(load_multi_families()["m_near_collinear"], seed=12)
    b = fam.generate("float64", 4, 2, count=15)
    together = exact(b.stations, b.ranges, objective="range")
    for i in range(15):
        alone = exact(b.stations[i : i + 1], b.ranges[i : i + 1], objective="range")
        assert alone.status[0] == together.status[i]
        assert list(alone.num_upper[0]) == list(together.num_upper[i])
        assert alone.den[0] == together.den[i] and alone.exp[0] == together.exp[i]


def test_a_failed_start_lower_than_the_certified_minimum_takes_the_valley_route(
    monkeypatch,
):
    """m_near_collinear, seed 12, n = 4, thickness 1e-3, case 8: Cartesian Newton
    certifies a minimum 8.7 m from the global one (objective 5.35e-5 against 3.43e-5),
    and its start in the lower valley fails to certify. A failed start that lies lower
    than the certified minimum goes the valley route, which certifies the lower one."""
    fam = dataclasses.replace(load_multi_families()["m_near_collinear"], seed=12)
    b = fam.generate("float64", 4, 2, count=15)
    st, rg = b.stations[8:9], b.ranges[8:9]
    found = exact(st, rg, objective="range")
    monkeypatch.setattr(valley, "minimize", lambda *a: None)
    cartesian = exact(st, rg, objective="range")
    c_found = _range_cost(st, rg, found.to_float64()[0])[0]
    c_cart = _range_cost(st, rg, cartesian.to_float64()[0])[0]
    assert found.status[0] == 0 and cartesian.status[0] == 0
    assert c_found < 0.7 * c_cart
    assert np.linalg.norm(found.to_float64()[0] - cartesian.to_float64()[0]) > 1.0
