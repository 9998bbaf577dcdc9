"""The square-root array factorizations against exact rational arithmetic: the
Householder triangularization of the time update and the Givens rotations of the
measurement update (roundoff.tracking.linalg), in float32 and float64."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roundoff.tracking import linalg


def _gram(rows: np.ndarray) -> list[list[Fraction]]:
    """M Mᵀ of one matrix, exactly."""
    q = [[Fraction(float(v)) for v in row] for row in rows]
    return [[sum((a * b for a, b in zip(p, r, strict=True)), Fraction(0)) for r in q] for p in q]


def _worst(got: list[list[Fraction]], want: list[list[Fraction]], scale: Fraction) -> float:
    return max(float(abs(g - w) / scale) for gr, wr in zip(got, want, strict=True)
               for g, w in zip(gr, wr, strict=True))  # fmt: skip


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_triangularize_is_a_lower_factor_of_a_at_within_a_few_units(dtype):
    rng = np.random.default_rng(7)
    u = np.finfo(dtype).eps / 2
    for m, k in ((6, 12), (7, 7), (3, 9)):
        A = rng.standard_normal((20, m, k)).astype(dtype)
        A[3] *= 1e-3  # a small factor beside unit ones in the batch
        L = linalg.triangularize(A)
        assert L.dtype == np.dtype(dtype)
        assert (np.triu(L, 1) == 0).all() and (np.diagonal(L, axis1=1, axis2=2) > 0).all()
        for i in range(A.shape[0]):
            want = _gram(A[i])
            scale = max(want[j][j] for j in range(m))
            assert _worst(_gram(L[i]), want, scale) < 4 * k * u


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_the_givens_update_is_the_orthogonal_image_of_the_pre_array(dtype):
    """[[√s, 0], [g, S⁺]] times its transpose is [[√r, hS], [0, S]] times its transpose,
    block by block, with S⁺ lower and a positive diagonal; so s = r + f fᵀ, K = g/√s is
    the Kalman gain and S⁺ S⁺ᵀ = P − K s Kᵀ."""
    rng = np.random.default_rng(11)
    u = np.finfo(dtype).eps / 2
    N, m = 30, 6
    S = np.tril(rng.standard_normal((N, m, m))).astype(dtype)
    idx = np.arange(m)
    S[:, idx, idx] = np.abs(S[:, idx, idx]) + np.asarray(0.1, dtype)
    h = rng.standard_normal((N, m)).astype(dtype)
    f = np.einsum("ni,nij->nj", h.astype(np.float64), S.astype(np.float64)).astype(dtype)
    root_r = np.full(N, 0.3, dtype=dtype)
    root_r[4] = np.asarray(1e-4, dtype)  # a precise measurement: most of P removed
    root_s, g, new = linalg.givens_update(S, f, root_r)
    assert root_s.dtype == g.dtype == new.dtype == np.dtype(dtype)
    assert (np.triu(new, 1) == 0).all() and (np.diagonal(new, axis1=1, axis2=2) > 0).all()
    for i in range(N):
        pre = np.zeros((m + 1, m + 1), dtype=dtype)
        pre[0, 0], pre[0, 1:], pre[1:, 1:] = root_r[i], f[i], S[i]
        post = np.zeros_like(pre)
        post[0, 0], post[1:, 0], post[1:, 1:] = root_s[i], g[i], new[i]
        want = _gram(pre)
        scale = max(want[j][j] for j in range(m + 1))
        assert _worst(_gram(post), want, scale) < 4 * (m + 1) * u


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    exponent=st.integers(-30, 30),
    dtype=st.sampled_from(["float32", "float64"]),
)
def test_givens_update_stays_orthogonal_at_any_scale(seed, exponent, dtype):
    """The same block identity for random pre-arrays scaled by 2^exponent (the rotations
    are scale-free: c and s are ratios), and r from a thousandth to a thousand times hS."""
    rng = np.random.default_rng(seed)
    u = np.finfo(dtype).eps / 2
    m = int(rng.integers(2, 8))
    scale = np.ldexp(1.0, exponent)
    S = np.tril(rng.standard_normal((1, m, m))) * scale
    S[0, np.arange(m), np.arange(m)] = np.abs(S[0, np.arange(m), np.arange(m)]) + 0.1 * scale
    S = S.astype(dtype)
    f = (rng.standard_normal((1, m)) * scale).astype(dtype)
    root_r = np.array([scale * 10.0 ** rng.uniform(-3, 3)], dtype=dtype)
    root_s, g, new = linalg.givens_update(S, f, root_r)
    assert np.triu(new[0], 1).max(initial=0) == 0 and (np.diagonal(new[0]) > 0).all()
    pre = np.zeros((m + 1, m + 1), dtype=dtype)
    pre[0, 0], pre[0, 1:], pre[1:, 1:] = root_r[0], f[0], S[0]
    post = np.zeros_like(pre)
    post[0, 0], post[1:, 0], post[1:, 1:] = root_s[0], g[0], new[0]
    want = _gram(pre)
    top = max(want[j][j] for j in range(m + 1))
    assert _worst(_gram(post), want, top) < 4 * (m + 1) * u
