"""certified: every answer the exact solution rounded once, every status the exact one.

The reference is the exact integer evaluation (roundoff.truth.solve). The bound's
constants are pinned by operands on which the double-word sum and product come within
a factor 2 of them (found by search, verified here in rational arithmetic), and the
rounding rule by intervals just inside and just outside a rounding cell.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

import roundoff
from roundoff import cases, truth
from roundoff.core.contract import MethodOutput
from roundoff.methods import certified as numpy_form
from roundoff.methods.compiled import _certified as scalar
from roundoff.methods.compiled import certified as kernel

FAMILIES = sorted(cases.load_families())
DTYPES = ("float32", "float64")
UINT = {"float32": np.uint32, "float64": np.uint64}


def same_bits(a: np.ndarray[Any, Any], b: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    """Equal bit patterns, or both NaN (a NaN's sign and payload carry no meaning)."""
    u = UINT[a.dtype.name]
    return (a.view(u) == b.view(u)) | (np.isnan(a) & np.isnan(b))


def assert_correctly_rounded(stations: Any, ranges: Any, dtype: str) -> np.ndarray[Any, Any]:
    """trilaterate(method="certified") against the exact solution rounded once: both
    branches bit for bit and the status; returns the exact status."""
    with np.errstate(all="ignore"):
        st = np.asarray(stations, dtype=np.float64).astype(dtype)
        rg = np.asarray(ranges, dtype=np.float64).astype(dtype)
    got = roundoff.trilaterate(st, rg, method="certified", dtype=dtype)
    exact = truth.solve(st, rg, dtype=dtype)
    up, lo = exact.rounded()
    assert got.upper.dtype == np.dtype(dtype) and got.lower.dtype == np.dtype(dtype)
    wrong = ~(same_bits(got.upper, up).all(axis=-1) & same_bits(got.lower, lo).all(axis=-1))
    wrong |= got.status != exact.status
    assert not wrong.any(), (
        f"{int(wrong.sum())} of {wrong.size} cases differ; first: stations "
        f"{st[wrong][0].tolist()}, ranges {rg[wrong][0].tolist()}: certified "
        f"{got.upper[wrong][0]}, {got.lower[wrong][0]}, {got.status[wrong][0]}; exact "
        f"{up[wrong][0]}, {lo[wrong][0]}, {exact.status[wrong][0]}"
    )
    return exact.status


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_is_the_exact_solution_correctly_rounded(family: str, dtype: str) -> None:
    batch = cases.load_families()[family].generate(dtype, instances=12)
    assert_correctly_rounded(batch.stations, batch.ranges, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("family", FAMILIES)
def test_kernel_and_numpy_form_agree_bit_for_bit_and_leave_the_same_cases(
    family: str, dtype: str
) -> None:
    batch = cases.load_families()[family].generate(dtype, instances=8)
    with np.errstate(all="ignore"):
        st, rg = batch.stations.astype(dtype), batch.ranges.astype(dtype)
    a, left_a = numpy_form.evaluate_marked(st, rg)
    # Float32 data: the compiled fast path runs inside the loop that also holds the
    # float64 stage (what certified runs); its first-stage cases are compared here.
    b, left_b = kernel.staged(st, rg)[:2] if dtype == "float32" else kernel.evaluate_marked(st, rg)
    assert (left_a == left_b).all()
    decided = ~left_a
    assert same_bits(a.upper[decided], b.upper[decided]).all()
    assert same_bits(a.lower[decided], b.lower[decided]).all()
    assert (a.status[decided] == b.status[decided]).all()


@pytest.mark.parametrize("family", FAMILIES)
def test_the_compiled_float64_stage_is_the_numpy_stage_bit_for_bit(family: str) -> None:
    """Float32 data: the float64 stage inside the kernel's loop (for small batches, where
    numpy's overhead on the stage outweighed the whole fast path) decides exactly the cases
    the numpy stage decides, with the same bits, and leaves the same ones."""
    batch = cases.load_families()[family].generate("float32", instances=8)
    with np.errstate(all="ignore"):
        st, rg = batch.stations.astype("float32"), batch.ranges.astype("float32")
    a, und_a, left_a = numpy_form.staged(st, rg, numpy_form.evaluate_marked)
    b, und_b, left_b = kernel.staged(st, rg)
    assert (und_a == und_b).all() and left_a.tolist() == left_b.tolist()
    assert b.upper.dtype == np.float32 and b.lower.dtype == np.float32
    done = np.ones(st.shape[0], dtype=bool)
    done[left_a] = False
    assert same_bits(a.upper[done], b.upper[done]).all()
    assert same_bits(a.lower[done], b.lower[done]).all()
    assert (a.status[done] == b.status[done]).all()


def test_the_float64_stage_leaves_float32_midpoints_to_the_exact_evaluation() -> None:
    """A float64 answer exactly halfway between two float32 numbers is not rounded by the
    stage (the exact value may lie on either side of the midpoint): the kernel's test of
    one value, at 1, at the subnormals and at the top of float32's range, against the
    numpy form's."""
    from roundoff.methods.compiled.certified import on_float32_midpoint

    one = np.float32(1.0)
    mid = np.float64(one) + 2.0**-24  # halfway between 1 and its float32 successor
    assert on_float32_midpoint(mid)
    assert not on_float32_midpoint(np.nextafter(mid, 2.0))
    assert not on_float32_midpoint(np.nextafter(mid, 0.0))
    assert not on_float32_midpoint(np.float64(one))
    # The smallest subnormal's midpoint, and the midpoint next to the largest float32.
    tiny = np.float64(np.finfo(np.float32).smallest_subnormal)
    assert on_float32_midpoint(tiny / 2) and on_float32_midpoint(tiny * 1.5)
    assert not on_float32_midpoint(tiny)
    big = np.float64(np.finfo(np.float32).max)
    below = np.float64(np.nextafter(np.finfo(np.float32).max, np.float32(0)))
    assert on_float32_midpoint((big + below) / 2)
    # Beyond float32's range the one midpoint is the overflow threshold itself.
    from roundoff.methods.compiled.certified import FLOAT32_OVERFLOW_MIDPOINT
    from roundoff.truth.float32 import FLOAT32_OVERFLOW_MIDPOINT as threshold
    from roundoff.truth.float32 import on_float32_midpoint as numpy_midpoint

    assert FLOAT32_OVERFLOW_MIDPOINT == threshold == big + 2.0**103
    assert on_float32_midpoint(threshold) and on_float32_midpoint(-threshold)
    assert not on_float32_midpoint(4.6e38) and not on_float32_midpoint(np.inf)
    assert not on_float32_midpoint(np.nextafter(threshold, 0.0))
    probe = np.array([mid, tiny / 2, tiny * 1.5, (big + below) / 2, 1.0, 0.1, -mid, 0.0])
    probe = np.concatenate([probe, [threshold, -threshold, 4.6e38, -1e300, np.inf, np.nan]])
    assert [bool(on_float32_midpoint(v)) for v in probe] == numpy_midpoint(probe).tolist()


def test_rounding_to_float32_overflows_beyond_the_threshold_whatever_the_remainder() -> None:
    """A value beyond float32's range rounds to inf: once read as a midpoint (inf = inf),
    a negative remainder turned it into the largest float32, and the exact evaluation
    missed OVERFLOW (certified answered NO_REAL_SOLUTION with a foot point at 3.4e38 where
    the exact foot point is 4.6e38; found by test_the_ends_of_the_range's search)."""
    from roundoff.truth.float32 import FLOAT32_OVERFLOW_MIDPOINT as threshold
    from roundoff.truth.float32 import round_pair_to_float32

    big = np.float32(np.finfo(np.float32).max)
    hi = np.array([4.6e38, -4.6e38, threshold, threshold, threshold, np.nextafter(threshold, 0.0)])
    lo = np.array([-1e20, 1e20, -1.0, 1.0, 0.0, 1e20])
    got = round_pair_to_float32(hi, lo)
    want = np.array([np.inf, -np.inf, big, np.inf, np.inf, big], dtype=np.float32)
    assert got.dtype == np.float32 and (got == want).all(), got
    # The case the search found, end to end.
    st = np.array(
        [[[2.0**126] * 3, [2.0**127, 2.0**126, 2.0**127], [2.0**126, 2.0**127, 2.0**127]]]
    )
    rg = np.array([[3.5 * 2.0**126, 2.0**126, 2.0**126]])
    assert_correctly_rounded(st, rg, "float32")


def test_the_fast_path_decides_generic_cases_and_leaves_the_boundaries() -> None:
    fams = cases.load_families()
    g = fams["generic"].generate("float64", instances=2000)
    _, left = kernel.evaluate_marked(g.stations, g.ranges)
    assert not left.any()
    g32 = fams["generic"].generate("float32", instances=2000)
    _, left, _ = kernel.staged(g32.stations.astype("float32"), g32.ranges.astype("float32"))
    assert left.mean() < 0.01
    # Collinear stations and exact tangency are decided exactly, never by the bound.
    for family in ("collinear", "tangent"):
        b = fams[family].generate("float64", instances=10)
        _, left = kernel.evaluate_marked(b.stations, b.ranges)
        assert left.all(), family


# -- the bound's constants --------------------------------------------------------------

# Float32 double words (hi, lo) on which the sum's and the product's error reach more
# than half of the bound's constant (2.06 u² of 3 u², 4.38 u² of 8 u²); found by a
# random search over near-cancelling sums and significands near 1.
SUM_OPERANDS = ((-1.0635308, 5.1743804e-08), (0.49445227, -8.397241e-10))
PRODUCT_OPERANDS = ((1.0356895, -5.7307357e-08), (1.0834914, -5.926719e-08))


def _fr(x: Any) -> Fraction:
    return Fraction(float(x))


def _triples(operands: Any, form: str) -> Any:
    t = np.float32
    if form == "kernel":
        return tuple((t(h), t(lo), t(0.0)) for h, lo in operands)
    return tuple((np.array([h], t), np.array([lo], t), np.zeros(1, t)) for h, lo in operands)


@pytest.mark.parametrize("form", ["kernel", "numpy"])
@pytest.mark.parametrize("op", ["add", "mul"])
def test_sum_and_product_bounds_hold_and_are_within_a_factor_two(op: str, form: str) -> None:
    operands = SUM_OPERANDS if op == "add" else PRODUCT_OPERANDS
    x, y = _triples(operands, form)
    ar = numpy_form._CertifiedArithmetic(np.dtype(np.float32))
    h, lo, err = getattr(scalar, op)(x, y) if form == "kernel" else getattr(ar, op)(x, y)
    xs, ys = (_fr(np.float32(v[0])) + _fr(np.float32(v[1])) for v in operands)
    exact = xs + ys if op == "add" else xs * ys
    error = abs(exact - (_fr(np.ravel(h)[0]) + _fr(np.ravel(lo)[0])))
    bound = _fr(np.ravel(err)[0])
    assert error <= bound  # halving the constant breaks this
    assert error > bound / 2  # doubling it breaks this


def test_the_constants_are_the_same_in_both_forms() -> None:
    assert (numpy_form.ADD_U2, numpy_form.MUL_U2, numpy_form.ROUNDING_U) == (
        scalar.ADD_U2,
        scalar.MUL_U2,
        scalar.ROUNDING_U,
    )


# -- the rounding rule -----------------------------------------------------------------

U = 2.0**-53
ETA = float(np.finfo(np.float64).smallest_subnormal)


@pytest.mark.parametrize(
    ("hi", "lo", "err", "accepted"),
    [
        (1.5, 0.0, U * (1 - 2**-20), True),  # half a gap is U on both sides of 1.5
        (1.5, 0.0, U, False),  # reaching the midpoint: not proven
        (1.5, U / 2, U / 2 * (1 - 2**-20), True),
        (1.5, U / 2, U / 2 * (1 + 2**-20), False),
        # Just above 1 the gap below is half: its midpoint is U / 2 away.
        (1.0, -U / 4, U / 4 * (1 - 2**-20), True),
        (1.0, -U / 4, U / 4 * (1 + 2**-20), False),
        (1.0, U / 4, 3 * U / 4 * (1 - 2**-20), True),
        (-1.0, U / 4, U / 4 * (1 - 2**-20), True),
        (-1.0, U / 4, U / 4 * (1 + 2**-20), False),
        # The subnormal range: only an exact value is accepted.
        (5 * ETA, 0.0, 0.0, True),
        (5 * ETA, 0.0, ETA, False),
        (float(np.finfo(np.float64).max), 0.0, 0.0, False),
    ],
)
@pytest.mark.parametrize("form", ["kernel", "numpy"])
def test_rounding_is_accepted_only_inside_the_cell(
    hi: float, lo: float, err: float, accepted: bool, form: str
) -> None:
    t = np.float64
    if form == "kernel":
        r = scalar.rounded((t(hi), t(lo), t(err)))
    else:
        ar = numpy_form._CertifiedArithmetic(np.dtype(t))
        r = ar.rounded((np.array([hi]), np.array([lo]), np.array([err])))[0]
    if accepted:
        assert r == hi
    else:
        assert np.isnan(r)


@pytest.mark.parametrize("form", ["kernel", "numpy"])
def test_an_exact_zero_is_positive_zero(form: str) -> None:
    t = np.float64
    if form == "kernel":
        r = scalar.rounded((t(-0.0), t(0.0), t(0.0)))
    else:
        ar = numpy_form._CertifiedArithmetic(np.dtype(t))
        r = ar.rounded((np.array([-0.0]), np.zeros(1), np.zeros(1)))[0]
    assert r == 0 and not np.signbit(r)


# -- properties at the edges of the input space -----------------------------------------

FLOAT = hs.sampled_from(DTYPES)


@settings(max_examples=25)
@given(
    dtype=FLOAT,
    stations=hs.lists(hs.integers(-40, 40), min_size=9 * 8, max_size=9 * 8),
    ranges=hs.lists(hs.integers(0, 90), min_size=3 * 8, max_size=3 * 8),
)
def test_integer_grids(dtype: str, stations: list[int], ranges: list[int]) -> None:
    st = np.array(stations, dtype=np.float64).reshape(8, 3, 3)
    rg = np.array(ranges, dtype=np.float64).reshape(8, 3)
    assert_correctly_rounded(st, rg, dtype)


# Integer vectors of integer length in a coordinate plane: (a, b, |.|).
_PYTHAGOREAN = ((3, 4, 5), (5, 12, 13), (8, 15, 17), (7, 24, 25), (20, 21, 29), (0, 7, 7))


@settings(max_examples=25)
@given(
    dtype=FLOAT,
    point=hs.lists(hs.integers(-1000, 1000), min_size=3, max_size=3),
    picks=hs.lists(
        hs.tuples(hs.sampled_from(_PYTHAGOREAN), hs.booleans(), hs.booleans(), hs.booleans()),
        min_size=3,
        max_size=3,
        unique_by=lambda t: (t[0], t[1], t[2], t[3]),
    ),
    axes=hs.permutations([0, 1, 2]),
    k=hs.integers(-60, 60),
)
def test_exact_tangency_built_in_integers(
    dtype: str, point: list[int], picks: Any, axes: list[int], k: int
) -> None:
    # The point lies in the stations' plane at integer distances: D4 = 0 exactly.
    p = np.array(point, dtype=np.float64)
    stations = []
    for (a, b, _), swap, sa, sb in picks:
        a, b = (b, a) if swap else (a, b)
        v = np.zeros(3)
        v[axes[0]], v[axes[1]] = (-a if sa else a), (-b if sb else b)
        stations.append(p + v)
    st = np.array(stations) * 2.0**k
    rg = np.array([c for (_, _, c), *_ in picks], dtype=np.float64) * 2.0**k
    status = assert_correctly_rounded(st[None], rg[None], dtype)
    exact = truth.solve(st[None].astype(dtype), rg[None].astype(dtype), dtype=dtype)
    if status[0] == 0:
        assert exact.sign_D4[0] == 0  # the construction is tangent where it is representable


@settings(max_examples=30)
@given(
    dtype=FLOAT,
    corners=hs.lists(hs.integers(-8, 8), min_size=9, max_size=9),
    direction=hs.lists(hs.floats(-1, 1), min_size=3, max_size=3),
    k=hs.integers(8, 1000),
)
def test_far_points(dtype: str, corners: list[int], direction: list[float], k: int) -> None:
    top = 120 if dtype == "float32" else 1000
    st = np.array(corners, dtype=np.float64).reshape(3, 3)
    d = np.array(direction) + np.array([0.0, 0.0, 1e-3])
    big = 2.0 ** min(k, top)
    # |p - p_i| in units of 2^k (its squares stay finite), scaled back exactly.
    rel = d / np.sqrt(d @ d) - st / big
    p = d / np.sqrt(d @ d) * big
    rg = np.sqrt((rel**2).sum(axis=1)) * big
    assert np.isfinite(p).all() and np.isfinite(rg).all()
    assert_correctly_rounded(st[None], rg[None], dtype)


@settings(max_examples=30)
@given(
    dtype=FLOAT,
    values=hs.lists(hs.floats(0.25, 4.0), min_size=12, max_size=12),
    k=hs.integers(-1100, 1030),
)
def test_the_ends_of_the_range(dtype: str, values: list[float], k: int) -> None:
    lo, hi = (-152, 126) if dtype == "float32" else (-1076, 1022)
    scale = 2.0 ** min(max(k, lo), hi)
    v = np.array(values)
    st = v[:9].reshape(3, 3) * scale
    rg = v[9:] * scale
    assert_correctly_rounded(st[None], rg[None], dtype)


def test_far_stations_are_not_called_degenerate() -> None:
    # stable and compensated answered DEGENERATE_STATIONS here (the example).
    st = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    for k in (37, 60, 100, 126):
        status = assert_correctly_rounded([st], [[2.0**k] * 3], "float32")
        assert status[0] == 0


def test_the_float64_stage_leaves_float32_midpoints_and_overflow_to_the_exact_evaluation():
    # A fake float64 stage that "proves" three answers: an ordinary one, one exactly on a
    # float32 midpoint (1 + 2^-24) and one beyond float32's range.
    st = np.zeros((3, 3, 3), np.float32)
    rg = np.zeros((3, 3), np.float32)
    values = np.array([1.25, 1.0 + 2.0**-24, 2.0**130])

    def proven(s: Any, r: Any) -> Any:
        assert s.dtype == np.float64 and r.dtype == np.float64
        up = np.repeat(values[:, None], 3, axis=1)
        return MethodOutput(up, up.copy(), np.zeros(3, np.uint8)), np.zeros(3, bool)

    out = MethodOutput(
        np.full((3, 3), np.nan, np.float32),
        np.full((3, 3), np.nan, np.float32),
        np.zeros(3, np.uint8),
    )
    left = numpy_form.through_float64(st, rg, out, np.arange(3), proven)
    assert left.tolist() == [1, 2]
    assert out.upper.dtype == np.float32 and (out.upper[0] == np.float32(1.25)).all()
    assert np.isnan(out.upper[1:]).all()
