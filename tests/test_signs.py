"""Robust signs of B1, B2, D4: right on every case, exact fallback only where needed."""

from __future__ import annotations

import numpy as np
import pytest

from roundoff.kernels.signs import robust_signs
from roundoff.truth import exact
from roundoff.truth.dyadic import scaled_integers


def _exact_signs(st, rg):
    n = st.shape[0]
    ints, _ = scaled_integers(np.concatenate([st.reshape(n, 9), rg], axis=1).astype(np.float64))
    p = [tuple(ints[:, 3 * i + j] for j in range(3)) for i in range(3)]
    q = exact.quantities(p[0], p[1], p[2], tuple(ints[:, 9 + j] for j in range(3)))
    return [np.sign(x).astype(int) for x in (q.b1, q.b2, q.F)]


def _foot_on_lines(rng, n, dtype):
    """Stations with a foot point exactly or nearly on a station line: B1 or B2 ≈ 0."""
    st = rng.normal(size=(n, 3, 3))
    t = rng.uniform(-1, 2, n)
    nrm = np.cross(st[:, 1] - st[:, 0], st[:, 2] - st[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    which = rng.integers(0, 2, n)
    other = np.where(which[:, None] == 0, st[:, 1], st[:, 2])
    off = 10.0 ** rng.uniform(-17, -1, n) * rng.choice([-1, 0, 1], n)
    pt = st[:, 0] + t[:, None] * (other - st[:, 0]) + off[:, None] * rng.normal(size=(n, 3))
    pt += nrm * rng.normal(size=(n, 1))
    rg = np.linalg.norm(st - pt[:, None], axis=2)
    return st.astype(dtype), rg.astype(dtype)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_robust_signs_equal_exact_signs_near_zero(dtype):
    rng = np.random.default_rng(12)
    st, rg = _foot_on_lines(rng, 3000, dtype)
    s1, s2, sF, used = robust_signs(st, rg)
    e1, e2, eF = _exact_signs(st, rg)
    np.testing.assert_array_equal(s1, e1)
    np.testing.assert_array_equal(s2, e2)
    np.testing.assert_array_equal(sF, eF)
    assert 0 < used.mean() < 1  # the filter decided some, the exact path the rest


def test_filter_decides_generic_cases_without_the_exact_path():
    rng = np.random.default_rng(13)
    st = rng.normal(size=(2000, 3, 3))
    rg = rng.uniform(1, 3, size=(2000, 3))
    *_, used = robust_signs(st, rg)
    assert used.mean() < 0.01


def test_exact_zero_is_reported_as_zero():
    # p4 = (4, 0, 3) over stations with integral ranges 5, 5, 13: its foot (4, 0, 0) is on
    # the line p1 p2, so the coefficient of v2 in formula (12), B2, is exactly 0.
    st = np.array([[[0.0, 0, 0], [8, 0, 0], [0, 12, 0]]])
    rg = np.array([[5.0, 5.0, 13.0]])
    e1, e2, _ = _exact_signs(st, rg)
    assert e2[0] == 0 and e1[0] != 0
    s1, s2, _, used = robust_signs(st, rg)
    assert s2[0] == 0 and s1[0] == e1[0] and used[0]
