"""Kahan's triangle and tetrahedron factorizations against exact values."""

from __future__ import annotations

from fractions import Fraction

import mpmath
import numpy as np
import pytest

from roundoff.kernels.cayley_menger import det5
from roundoff.kernels.factorizations import (
    heron_area,
    tetrahedron_volume,
    tetrahedron_volume_cayley_menger,
    triangle_area,
)


def exact_area(a: float, b: float, c: float) -> mpmath.mpf:
    """Area of the triangle with these exact float edge lengths (mpmath, 200 bits)."""
    A, B, C = (Fraction(x) ** 2 for x in (a, b, c))
    p16 = 2 * A * B + 2 * B * C + 2 * C * A - A * A - B * B - C * C
    with mpmath.workprec(200):
        return mpmath.sqrt(mpmath.mpf(p16.numerator) / p16.denominator) / 4 if p16 > 0 else None


def _cm36(s: dict[str, Fraction]) -> Fraction:
    """36 V² from squared edge lengths (exact Cayley–Menger determinant)."""
    # Vertices A, B, C, D: |AB| = W, |AC| = V, |AD| = u, |BC| = U, |BD| = v, |CD| = w.
    z = Fraction(0)
    one = Fraction(1)
    m = [
        [z, one, one, one, one],
        [one, z, s["W"], s["V"], s["u"]],
        [one, s["W"], z, s["U"], s["v"]],
        [one, s["V"], s["U"], z, s["w"]],
        [one, s["u"], s["v"], s["w"], z],
    ]
    return det5(m) / 8


def exact_volume(u, v, w, U, V, W, with_kappa=True) -> tuple[mpmath.mpf | None, float]:
    """Exact volume of a tetrahedron with these float edge lengths, and the relative
    condition number κ = Σ_i |∂V/∂l_i| l_i / V of the volume in the edge lengths."""
    s = {k: Fraction(x) ** 2 for k, x in zip("uvwUVW", (u, v, w, U, V, W), strict=True)}
    d = _cm36(s)
    if d <= 0:
        return None, float("inf")
    # 36 V² is quadratic in each s_i, so the central difference is its exact derivative.
    kappa = Fraction(0)
    for key in s if with_kappa else ():
        up, dn = dict(s), dict(s)
        up[key] += 1
        dn[key] -= 1
        kappa += abs((_cm36(up) - _cm36(dn)) / 2) * s[key]
    with mpmath.workprec(200):
        vol = mpmath.sqrt(mpmath.mpf(d.numerator) / d.denominator) / 6
    return vol, float(kappa / d)


def thin_triangles(kind: str, dtype: str, count: int, rng: np.random.Generator):
    """Edge lengths (rounded to dtype) of needles (one tiny edge) or caps (one angle ~180°)."""
    lo = {"float32": {"needle": -6, "cap": -3}, "float64": {"needle": -12, "cap": -7}}
    eps = 10.0 ** rng.uniform(lo[dtype][kind], -1, count)
    if kind == "needle":
        C = np.stack([1 + rng.uniform(-1, 1, count) * eps, eps], axis=1)
    else:
        C = np.stack([rng.uniform(0.2, 0.8, count), eps], axis=1)
    A, B = np.zeros((count, 2)), np.tile([1.0, 0.0], (count, 1))
    edges = [
        np.linalg.norm(B - C, axis=1),
        np.linalg.norm(C - A, axis=1),
        np.linalg.norm(B - A, axis=1),
    ]
    perm = rng.permutation(3)  # the functions must accept any order
    return [edges[i].astype(dtype) for i in perm]


def ulps(got, want, dtype) -> float:
    ulp = float(np.spacing(np.array(float(want), dtype=dtype)))
    return abs(float(got) - float(want)) / ulp


@pytest.mark.parametrize("kind", ["needle", "cap"])
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_kahan_area_within_5_ulps_on_needles_and_caps_where_heron_fails(kind, dtype):
    rng = np.random.default_rng(5)
    a, b, c = thin_triangles(kind, dtype, 400, rng)
    kahan = triangle_area(a, b, c)
    heron = heron_area(a, b, c)
    assert kahan.dtype == np.dtype(dtype) and heron.dtype == np.dtype(dtype)
    k_err, h_err = [], []
    for i in range(a.size):
        want = exact_area(float(a[i]), float(b[i]), float(c[i]))
        if want is None:
            continue
        k_err.append(ulps(kahan[i], want, dtype))
        h_err.append(ulps(heron[i], want, dtype) if np.isfinite(heron[i]) else np.inf)
    assert len(k_err) > 300
    # Boldo's bound for the sorted formula: ~4.75 ulps (binary64, no underflow).
    assert max(k_err) <= 5.0
    # The contrast: the textbook formula loses most digits on the same triangles.
    assert np.median(h_err) > 1e3 * max(1.0, np.median(k_err))


def test_triangle_area_nan_where_no_triangle_and_edge_order_free():
    assert np.isnan(triangle_area(1.0, 1.0, 3.0))
    assert np.isnan(triangle_area(-1.0, 1.0, 1.0))
    assert float(triangle_area(3.0, 4.0, 5.0)) == 6.0  # exact by construction
    vals = [triangle_area(*p) for p in ([3.0, 4.0, 5.0], [5.0, 3.0, 4.0], [4.0, 5.0, 3.0])]
    assert all(float(v) == 6.0 for v in vals)


def test_float32_area_runs_in_float32():
    a, b, c = (np.float32(x) for x in (1.0, 1.0, 1e-3))
    got = triangle_area(a, b, c)
    assert got.dtype == np.float32
    exact = exact_area(float(a), float(b), float(c))
    assert ulps(got, exact, "float32") <= 5
    # A float64 evaluation rounded to float32 need not agree bit for bit, but must be as close.
    assert ulps(np.float32(triangle_area(1.0, 1.0, float(c))), exact, "float32") <= 1


def random_tetrahedra(rng, count, flat: bool, thin_base: bool):
    P = rng.normal(size=(count, 4, 3))
    if thin_base:  # base A, B, C nearly collinear (cap)
        t = rng.uniform(0.2, 0.8, count)
        P[:, 2] = P[:, 0] + t[:, None] * (P[:, 1] - P[:, 0]) + 1e-6 * rng.normal(size=(count, 3))
    if flat:  # apex D near the base plane
        n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
        n /= np.linalg.norm(n, axis=1)[:, None]
        P[:, 3] -= (np.einsum("ij,ij->i", P[:, 3] - P[:, 0], n) - 1e-7)[:, None] * n
    d = lambda i, j: np.linalg.norm(P[:, i] - P[:, j], axis=1)  # noqa: E731
    # u, v, w at D; U, V, W opposite.
    return d(0, 3), d(1, 3), d(2, 3), d(1, 2), d(2, 0), d(0, 1)


def rel_errors(vol, edges, with_kappa=False):
    out, kap = [], []
    for i in range(vol.size):
        want, kappa = exact_volume(*(float(e[i]) for e in edges), with_kappa=with_kappa)
        if want is None:
            continue
        out.append(abs(float(vol[i]) - float(want)) / float(want))
        kap.append(kappa)
    return (np.array(out), np.array(kap)) if with_kappa else np.array(out)


def test_kahan_volume_error_follows_the_conditioning_on_flat_tetrahedra():
    """A flat tetrahedron's volume is ill-conditioned in its edge lengths (κ ~ L²/h²,
    here ~1e15): no formula can beat κ·u. Kahan's stays well inside it (measured
    max error / (κ u) 0.21, median 0.026 on this seed); the Cayley–Menger
    determinant is ~8× worse at the median and up to 3.9 κ u, and sometimes
    loses the sign (NaN)."""
    rng = np.random.default_rng(8)
    edges = random_tetrahedra(rng, 150, flat=True, thin_base=False)
    k, kappa = rel_errors(tetrahedron_volume(*edges), edges, with_kappa=True)
    cm = rel_errors(tetrahedron_volume_cayley_menger(*edges), edges)
    u = 2.0**-53
    assert len(k) > 120 and np.median(kappa) > 1e12
    assert np.all(np.isfinite(k))
    assert np.max(k / (kappa * u)) <= 1
    assert np.nanmedian(cm) > 3 * np.median(k)


def test_kahan_volume_few_ulps_on_generic_tetrahedra():
    rng = np.random.default_rng(10)
    edges = random_tetrahedra(rng, 150, flat=False, thin_base=False)
    k, kappa = rel_errors(tetrahedron_volume(*edges), edges, with_kappa=True)
    u = 2.0**-53
    assert np.max(k / (np.maximum(kappa, 1) * u)) <= 8


def test_stable_apex_matters_on_thin_bases():
    rng = np.random.default_rng(9)
    edges = random_tetrahedra(rng, 150, flat=False, thin_base=True)
    stable = rel_errors(tetrahedron_volume(*edges), edges)
    first = rel_errors(tetrahedron_volume(*edges, apex="first"), edges)
    assert np.median(first) > 100 * np.median(stable)


def test_tetrahedron_volume_shapes_dtypes_and_non_tetrahedra():
    # Regular tetrahedron of edge 1: V = 1 / (6 sqrt 2).
    vol = tetrahedron_volume(*([1.0] * 6))
    assert abs(float(vol) - 1 / (6 * np.sqrt(2))) < 4e-16
    v32 = tetrahedron_volume(*([np.ones(4, np.float32)] * 6))
    assert v32.dtype == np.float32 and v32.shape == (4,)
    # Face (u, v, W) violates the triangle inequality.
    assert np.isnan(tetrahedron_volume(1.0, 1.0, 1.0, 1.0, 1.0, 3.0))
    # Valid faces, but no real tetrahedron (Cayley–Menger negative).
    assert np.isnan(tetrahedron_volume(1.0, 1.0, 1.0, 1.9, 1.9, 1.9))
    with pytest.raises(ValueError, match="apex"):
        tetrahedron_volume(*([1.0] * 6), apex="last")
