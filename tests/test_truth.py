"""The exact ground truth, cross-checked against plain mpmath with precision doubling."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from roundoff import Status, cases, truth
from roundoff.truth import exact
from roundoff.truth.dyadic import integer_case, scaled_integers


def mp_formula12(st: np.ndarray, rg: np.ndarray, prec: int) -> list[mpmath.mpf]:
    """Formula (12) in mpmath at ``prec`` bits on the exact float inputs; 6 coordinates."""
    with mpmath.workprec(prec):
        values = [mpmath.mpf(float(x)) for x in np.ravel(st)] + [mpmath.mpf(float(x)) for x in rg]
    return mp_formula12_values(values, prec)


def mp_formula12_values(values: list, prec: int) -> list[mpmath.mpf]:
    """Formula (12) at ``prec`` bits on 12 mpmath inputs (9 station coordinates, 3 ranges)."""
    with mpmath.workprec(prec):
        p = [values[0:3], values[3:6], values[6:9]]
        r = values[9:12]
        v1 = [p[1][i] - p[0][i] for i in range(3)]
        v2 = [p[2][i] - p[0][i] for i in range(3)]
        dot = lambda a, b: a[0] * b[0] + a[1] * b[1] + a[2] * b[2]  # noqa: E731
        n = [
            v1[1] * v2[2] - v1[2] * v2[1],
            v1[2] * v2[0] - v1[0] * v2[2],
            v1[0] * v2[1] - v1[1] * v2[0],
        ]
        D3 = dot(n, n)
        s12, s13, g = dot(v1, v1), dot(v2, v2), dot(v1, v2)
        e1 = (s12 + r[0] ** 2 - r[1] ** 2) / 2
        e2 = (s13 + r[0] ** 2 - r[2] ** 2) / 2
        B2 = s12 * e2 - e1 * g
        B1 = g * e2 - e1 * s13
        D4 = r[0] ** 2 * D3 + e1 * B1 - e2 * B2
        h = mpmath.sqrt(D4) if D4 > 0 else mpmath.mpf(0)
        up = [p[0][i] + (-B1 * v1[i] + B2 * v2[i] + h * n[i]) / D3 for i in range(3)]
        lo = [p[0][i] + (-B1 * v1[i] + B2 * v2[i] - h * n[i]) / D3 for i in range(3)]
        return up + lo


def mp_converged(st, rg, scale: float, bits: int = 150) -> list[mpmath.mpf]:
    """Double the precision until two consecutive results agree to 2^-bits · scale."""
    prec = 64
    last = mp_formula12(st, rg, prec)
    while True:
        prec *= 2
        cur = mp_formula12(st, rg, prec)
        if max(abs(a - b) for a, b in zip(cur, last, strict=True)) <= mpmath.ldexp(scale, -bits):
            return cur
        last = cur
        assert prec < 1 << 16, "mpmath did not converge"


def _near_singular_cases(dtype):
    fams = cases.load_families()
    out = []
    for name in ("near_plane", "generic"):
        b = fams[name].generate(dtype, instances=3)
        out += [(b.stations[i].astype(dtype), b.ranges[i]) for i in range(b.ranges.shape[0])]
    # Needle stations and a foot point on the station line p1 p2.
    st = np.array([[0.0, 0, 0], [1, 1e-9, 0], [2, 0, 0]]).astype(dtype)
    out.append((st, np.linalg.norm(st.astype(float) - [0.5, 0, 0.3], axis=1).astype(dtype)))
    # Exactly on the base plane (tangent), and inconsistent ranges.
    st = np.array([[0.0, 0, 0], [3, 0, 0], [0, -3, 0]]).astype(dtype)
    out.append((st, np.array([4.0, 5.0, 7.0], dtype)))
    out.append((st, np.array([1.0, 1.5, 1.2], dtype)))
    return out


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_truth_matches_mpmath_precision_doubling_on_near_singular_cases(dtype):
    for st, rg in _near_singular_cases(dtype):
        ref = truth.solve(st, rg, dtype=dtype)
        S = max(float(np.abs(st).max()), 1.0)
        want = mp_converged(st, rg, S)
        got = list(ref.upper) + list(ref.lower)
        with mpmath.workprec(400):
            for a, b in zip(got, want, strict=True):
                assert abs(a - b) <= mpmath.ldexp(S, -140), (st, rg, a, b)


def test_exact_statuses_and_signs():
    st = np.array([[0.0, 0, 0], [3, 0, 0], [0, -3, 0]])
    rg = np.array([[4.0, 5.0, 7.0], [1.0, 1.5, 1.2], [4.0, 5.0, 6.0], [np.nan, 1, 1]])
    ref = truth.solve(st, rg)
    assert ref.status.tolist() == [
        Status.OK,
        Status.NO_REAL_SOLUTION,
        Status.OK,
        Status.INVALID_INPUT,
    ]
    assert ref.sign_D4.tolist() == [0, -1, 1, 0]
    up, lo = ref.to_float64()
    np.testing.assert_array_equal(up[0], [0.0, 4.0, 0.0])  # exact: the tangent point
    np.testing.assert_array_equal(up[1], lo[1])  # foot point for both branches
    assert np.isnan(up[3]).all()
    col = truth.solve([[0, 0, 0], [1, 1, 1], [3, 3, 3]], [1, 2, 3])
    assert int(col.status) == Status.DEGENERATE_STATIONS and int(col.sign_D3) == 0


def test_exact_integer_identity_8_holds():
    # B2² = D3 · D(p1,p2,p4) - s12 · D4 exactly, in the doubled integer quantities.
    rng = np.random.default_rng(4)
    vals = rng.normal(size=(50, 12))
    ints, _ = scaled_integers(vals)
    for row in ints:
        q = exact.quantities(tuple(row[0:3]), tuple(row[3:6]), tuple(row[6:9]), tuple(row[9:12]))
        # (2 B2)² = D3 (4 D124) - s12 (4 D4)
        assert q.b2 * q.b2 == q.D3 * q.D124x4 - q.s12 * q.F
        assert q.b1 * q.b1 == q.D3 * q.D134x4 - q.s13 * q.F


def test_rounded_outputs_are_correctly_rounded():
    st = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    rg = np.array([1.0, 1.1, 1.3])
    ref = truth.solve(st, rg, dtype="float32")
    up32, _ = ref.rounded()
    assert up32.dtype == np.float32
    exact_up = ref.upper
    (hi, lo), _ = ref.to_float64_pair()
    with mpmath.workprec(400):
        for got, want in zip(up32, exact_up, strict=True):
            # Correct rounding: no float32 is closer to the exact value.
            err = abs(mpmath.mpf(float(got)) - want)
            for nb in (
                np.nextafter(got, np.float32(np.inf)),
                np.nextafter(got, np.float32(-np.inf)),
            ):
                assert err <= abs(mpmath.mpf(float(nb)) - want)
        for h, low, want in zip(hi, lo, exact_up, strict=True):
            assert abs(mpmath.mpf(float(h)) + mpmath.mpf(float(low)) - want) < mpmath.mpf(2) ** -100


def test_truth_inputs_are_rounded_to_the_dtype_first():
    st = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    rg = np.array([1.0, 1.1, 1.3])
    a = truth.solve(st, rg, dtype="float32")
    b = truth.solve(st.astype(np.float32), rg.astype(np.float32), dtype="float64")
    assert all(x == y for x, y in zip(a.upper, b.upper, strict=True))  # exactness is the point
    c = truth.solve(st, rg, dtype="float64")
    assert any(x != y for x, y in zip(a.upper, c.upper, strict=True))


def test_prec_below_design_minimum_is_refused():
    with pytest.raises(ValueError, match="prec"):
        truth.solve(np.eye(3), [1, 1, 1], prec=100)


def _mp_parts(st, rg, prec=400):
    """foot, height, normal, sqrt(D4) by mpmath at ``prec`` bits."""
    up_lo = mp_formula12(st, rg, prec)
    with mpmath.workprec(prec):
        up, lo = up_lo[:3], up_lo[3:]
        foot = [(a + b) / 2 for a, b in zip(up, lo, strict=True)]
        d = [(a - b) / 2 for a, b in zip(up, lo, strict=True)]
        h = mpmath.sqrt(sum(x * x for x in d))
        p = [[mpmath.mpf(float(x)) for x in row] for row in st]
        v1 = [p[1][i] - p[0][i] for i in range(3)]
        v2 = [p[2][i] - p[0][i] for i in range(3)]
        n = [
            v1[1] * v2[2] - v1[2] * v2[1],
            v1[2] * v2[0] - v1[0] * v2[2],
            v1[0] * v2[1] - v1[1] * v2[0],
        ]
        nn = mpmath.sqrt(sum(x * x for x in n))
        # D4 = height² · D3 = (height · |n|)².
        return foot, h, [x / nn for x in n], h * nn


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_exact_foot_height_normal_and_volume_match_mpmath(dtype):
    for st, rg in _near_singular_cases(dtype):
        ref = truth.solve(st, rg, dtype=dtype)
        if ref.status & ~Status.NO_REAL_SOLUTION:
            continue
        foot, h, normal, root = _mp_parts(st, rg)
        got = ref.intermediates
        scale = max(float(abs(x)) for x in foot) or 1.0
        for i in range(3):
            # foot: correctly rounded; the others within a few float64 ulps.
            assert abs(got["foot"][i] - float(foot[i])) <= 2**-52 * scale
            assert abs(got["normal"][i] - float(normal[i])) <= 2**-50
        if ref.status & Status.NO_REAL_SOLUTION:
            assert got["height"] == 0.0 and got["sqrt_D4"] == 0.0  # exactness is the point
        else:
            assert abs(got["height"] - float(h)) <= 2**-50 * float(h)
            assert abs(got["sqrt_D4"] - float(root)) <= 2**-50 * float(root)


def test_sqrt_quotient_keeps_its_digits_for_tiny_and_huge_quotients():
    # The height is sqrt(4 D4 / D3) / 2 in integer units: the quotient can be far below 1.
    for num, den, want in ((1, 10**400, mpmath.mpf(10) ** -200), (10**401, 10, 10**200)):
        q, e = exact.sqrt_quotient(num, den, 64)
        assert q.bit_length() >= 64
        assert abs(mpmath.mpf(q) / mpmath.mpf(2) ** e / want - 1) < mpmath.mpf(2) ** -62
    assert exact.sqrt_quotient(0, 5, 64) == (0, 0)
    assert exact.sqrt_quotient(-3, 5, 64) == (0, 0)


def _mpmath_round_sqrt(d2: int, k: int, bits: int) -> float:
    # mpmath's square root is correctly rounded at the requested precision.
    from mpmath import libmp

    root = libmp.mpf_sqrt(libmp.from_int(d2), bits, libmp.round_nearest)
    return float(mpmath.mpf(libmp.mpf_shift(root, k)))


@pytest.mark.parametrize("bits", [24, 53])
def test_range_square_root_is_mpmaths_correct_rounding_bit_for_bit(bits):
    """The integer square root the case ranges use rounds as mpmath does: random
    integers of 1–260 bits at exponents from subnormal to overflow, exact midpoints
    (ties to even) and their neighbours one unit away."""
    import math
    import random

    from roundoff.truth.ranges import _round_sqrt

    rnd = random.Random(bits)
    args = [
        (rnd.getrandbits(rnd.randint(1, 260)) or 1, rnd.randint(-1200, 1100)) for _ in range(4000)
    ]
    for j in (0, 1, 7, 30):
        for a in (0, 1, 18, 1000):
            tie = ((1 << bits) + 2 * a + 1) ** 2 << (2 * j)  # sqrt = a midpoint, exactly
            args += [(tie + d, k - j) for d in (-1, 0, 1) for k in (-1100, -149, 0, 960)]
    args += [(0, 0), (1, 0), (4, -3)]
    ties = 0
    for d2, k in args:
        got, want = _round_sqrt(d2, k, bits), _mpmath_round_sqrt(d2, k, bits)
        assert got == want or (math.isinf(got) and math.isinf(want)), (d2, k, got, want)
        ties += math.isqrt(d2) ** 2 == d2 and math.isqrt(d2).bit_length() == bits + 1
    assert ties >= 16  # the midpoints were really exercised


def test_integer_case_is_exact_and_its_kept_copy_cannot_be_changed_by_a_caller():
    from fractions import Fraction

    st = np.array([[0.1, -3.0, 2.0**-40], [1e5, 0.5, -0.25], [7.0, 1.0, 3.0], [0, 0, 1e-3]])
    rg = np.array([1.5, 2.0**-30, 3.25, 1e4], dtype=np.float32)
    A, R, k = integer_case(st, rg)
    unit = Fraction(2) ** k
    assert [[Fraction(a) * unit for a in row] for row in A] == [
        [Fraction(float(v)) for v in row] for row in st
    ]
    assert [Fraction(r) * unit for r in R] == [Fraction(float(r)) for r in rg]
    A[0][0], R[0] = -1, -1  # a caller's lists are its own
    again = integer_case(st, rg)
    assert again[0][0][0] != -1 and again[1][0] != -1
