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
