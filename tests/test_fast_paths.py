"""The shortcuts that make ``compensated_newton`` and ``multilaterate`` fast change no
answer: the fused multiply-add and the borrowed views of the kernels, the shape flags
computed only where the stations are not certainly spread in three dimensions, and the
whole-batch input checks and scaling test."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from roundoff.cases.multistation import load_multi_families
from roundoff.core.inputs import _input_flags, prepare_multi
from roundoff.core.status import Status


@pytest.mark.parametrize("dt", [np.float32, np.float64])
def test_fma_rounds_once_in_the_kernels_dtype(dt) -> None:
    """fma(a, b, −ab) is the exact error of the rounded product (one rounding of
    a·b + c, representable here), in the inputs' dtype; a·b − p rounded twice is not."""
    import numba

    from roundoff.kernels.jit import OPTIONS
    from roundoff.kernels.llvm_ops import fma

    @numba.njit(**OPTIONS)
    def errors(a, b, out, twice):
        for i in range(a.shape[0]):
            p = a[i] * b[i]
            out[i] = fma(a[i], b[i], -p)
            twice[i] = a[i] * b[i] - p

    rng = np.random.default_rng(5)
    a, b = rng.uniform(-4, 4, 500).astype(dt), rng.uniform(-4, 4, 500).astype(dt)
    out, twice = np.empty_like(a), np.empty_like(a)
    errors(a, b, out, twice)
    assert out.dtype == dt
    exact = [
        Fraction(float(x)) * Fraction(float(y)) - Fraction(float(x * y))
        for x, y in zip(a, b, strict=True)
    ]
    assert all(Fraction(float(e)) == x for e, x in zip(out, exact, strict=True))
    assert np.count_nonzero(out) > 400 and not np.any(twice)


def test_a_borrowed_view_reads_and_writes_its_owner() -> None:
    """The view the kernels take of their workspace is the same memory, not a copy."""
    import numba

    from roundoff.kernels.jit import OPTIONS
    from roundoff.kernels.llvm_ops import borrowed

    @numba.njit(**OPTIONS)
    def through(a):
        v = borrowed(a)
        for i in range(v.shape[0]):
            for j in range(v.shape[1]):
                v[i, j] = v[i, j] * 2.0 + i
        return v.sum()

    a = np.arange(12.0).reshape(4, 3)
    total = through(a)
    assert a.tolist() == [[2 * (3 * i + j) + i for j in range(3)] for i in range(4)]
    assert total == a.sum()


def _one_call(st, rg):
    """compensated_newton as it was before the deferred flags: every case's shape flags,
    then one kernel call."""
    from roundoff.methods.compiled._range_solve import solve_batch
    from roundoff.multi._common import COPLANAR, DEGENERATE, centred, orient, shape_flags
    from roundoff.truth.intmat import exact_shape

    _, a = centred(st)
    cop, col, nor = shape_flags(a)
    flagged = np.flatnonzero((cop | col) & np.isfinite(st).all(axis=(1, 2)))
    if flagged.size:
        cop[flagged], col[flagged] = exact_shape(st[flagged])
    N = st.shape[0]
    up, low = np.empty((N, 3), st.dtype), np.empty((N, 3), st.dtype)
    code, iters = np.zeros(N, np.int8), np.zeros(N, np.int32)
    nor = np.ascontiguousarray(nor, dtype=st.dtype)
    solve_batch(st, rg, np.ones_like(rg), cop, col, nor, up, low, code, iters)
    status = np.where(code == 1, int(Status.NOT_CONVERGED), 0)
    status |= np.where(cop, COPLANAR, 0) | np.where(col, DEGENERATE, 0)
    if cop.any():
        u2, l2 = orient(up, low, st, nor)
        up, low = np.where(cop[:, None], u2, up), np.where(cop[:, None], l2, low)
    return up, low, status


@pytest.mark.parametrize("dt", ["float32", "float64"])
def test_shape_flags_only_where_needed_change_no_answer(dt: str) -> None:
    """Every multi-station family (well spread, nearly coplanar, nearly collinear, exactly
    coplanar rows mixed in, a NaN row): the same bits as with every case's flags."""
    from roundoff.multi.compensated import solve_compensated_newton

    fams = load_multi_families()
    parts = []
    for fam in fams.values():
        if 4 in fam.stations:
            b = fam.generate(dt, 4, len(fam.values) - 1, count=40)
            parts.append((b.stations, b.ranges.astype(b.stations.dtype)))
    assert len(parts) >= 6
    st = np.concatenate([p[0] for p in parts])
    rg = np.concatenate([p[1] for p in parts])
    st[3, :, 2] = 0  # exactly coplanar
    st[5, 1] = np.nan  # not finite
    st, rg = np.ascontiguousarray(st), np.ascontiguousarray(rg)
    mine = solve_compensated_newton(st, rg, "range")
    up, low, status = _one_call(st, rg)
    assert mine.status.tolist() == status.tolist()
    assert status[3] & int(Status.COPLANAR_STATIONS) and status[5] != 0
    for got, want in ((mine.upper, up), (mine.lower, low)):
        assert np.array_equal(got, want, equal_nan=True)


@pytest.mark.parametrize("dt", ["float32", "float64"])
def test_whole_batch_input_checks_flag_like_the_per_case_ones(dt: str) -> None:
    """A clean batch takes the whole-batch path; one bad value of each kind (NaN, inf, a
    negative range, one that rounds to −0 in float32, one that overflows when rounded)
    takes the per-case one, and each flag is the per-case rule's."""
    rng = np.random.default_rng(2)
    st = rng.uniform(-5, 5, (8, 4, 3))
    rg = rng.uniform(1, 9, (8, 4))
    clean = prepare_multi(st, rg, dt)
    assert not clean.status.any()
    st[1, 2, 0], st[2, 0, 1] = np.nan, np.inf
    rg[3, 1], rg[4, 0] = -1.0, -1e-50
    st[5, 3, 2] = 1e39  # finite in float64, inf in float32
    got = prepare_multi(st, rg, dt).status
    with np.errstate(over="ignore"):
        want = _input_flags(st, rg, st.astype(dt), rg.astype(dt))
    assert got.tolist() == want.tolist()
    invalid = int(Status.INVALID_INPUT)
    assert [bool(s & invalid) for s in got[:5]] == [False, True, True, True, True]
    assert bool(got[5] & int(Status.OVERFLOW)) == (dt == "float32")


@pytest.mark.parametrize("dt", ["float32", "float64"])
def test_the_whole_batch_scaling_test_shifts_like_the_per_case_one(dt: str) -> None:
    """Cases at the band's edges (largest magnitude 2^band, just below it, 2^(−band−1),
    just below that, ranges tiny beside large stations, all zero): the shifts are those
    of the per-case rule, and an in-band batch is returned as it is."""
    from roundoff.multi.solve import SCALE_BAND, _normalized

    band = SCALE_BAND[dt]
    f = np.dtype(dt).type
    rng = np.random.default_rng(4)
    st = rng.uniform(0.25, 0.5, (7, 4, 3)).astype(dt)
    rg = rng.uniform(0.25, 0.5, (7, 4)).astype(dt)
    st[1, 0, 0] = np.ldexp(f(1), band)
    st[2, 0, 0] = np.nextafter(np.ldexp(f(1), band), f(0))
    st[3] = np.ldexp(f(1), -band - 1)
    rg[3] = np.ldexp(f(1), -band - 1)
    st[4] /= np.ldexp(f(1), band + 2)
    rg[4] = np.nextafter(np.ldexp(f(1), -band - 1), f(0))
    rg[5] = np.ldexp(f(1), -band - 8)  # the stations keep the case in the band
    st[6], rg[6] = 0, 0
    _, _, shift = _normalized(st, rg)
    big = np.maximum(np.abs(st).max(axis=(1, 2)), np.abs(rg).max(axis=1))
    _, e = np.frexp(np.where(big > 0, big, 1))
    want = np.where((e > band) | (e < -band), e, 0)
    assert shift is not None and shift.tolist() == want.tolist()
    assert [bool(s) for s in shift] == [False, True, False, False, True, False, False]
    inside = np.delete(np.arange(7), [1, 4])
    s2, r2, none = _normalized(st[inside], rg[inside])
    assert none is None and np.array_equal(s2, st[inside]) and np.array_equal(r2, rg[inside])


@pytest.mark.parametrize("dt", ["float32", "float64"])
def test_a_kernel_and_its_numpy_form_give_the_same_bytes(dt: str) -> None:
    """Byte for byte, NaNs included: an arithmetic NaN's sign is the processor's, and the
    compiled compensated kernel's were negative where its numpy form's were positive
    (needle, far and collinear cases), so an answer's bytes depended on whether the
    kernel had finished compiling. Through ``evaluate`` and ``trilaterate`` (its one pass
    and its general path) every NaN is numpy's positive one."""
    import roundoff
    from roundoff import cases
    from roundoff.api import solve as api
    from roundoff.methods import get_method
    from roundoff.methods.registry import kernel_for

    fams = cases.load_families()
    st = np.concatenate([fams[f].generate(dt, instances=60).stations for f in ("needle", "far")])
    rg = np.concatenate([fams[f].generate(dt, instances=60).ranges for f in ("needle", "far")])
    st, rg = st.astype(dt), rg.astype(dt)
    positive = np.array(np.nan, dtype=dt).view(f"u{np.dtype(dt).itemsize}")
    for name in ("compensated", "formula12", "naive"):
        m = get_method(name)
        with np.errstate(all="ignore"):
            raw = kernel_for(name, dt, wait=True)(st, rg)
            ref = m.reference(st, rg)
            ev = m.evaluate(st, rg)
            one = roundoff.trilaterate(st, rg, method=name, dtype=dt)
            s2, r2, shape = api.shaped(st, rg)
            gen = api._general(m, s2, r2, shape, np.dtype(dt), np.dtype(dt))
        assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(raw, ref, strict=True))
        for a, b in ((ev.upper, ref.upper), (one.upper, gen.upper), (one.lower, gen.lower)):
            nan = np.isnan(b)
            assert a.tobytes() == np.where(nan, np.nan, b).astype(dt).tobytes(), name
            assert (a[nan].view(positive.dtype) == positive).all(), name


@pytest.mark.parametrize("dt", ["float32", "float64"])
def test_only_sets_the_shape_flags_cannot_touch_are_solved_without_them(dt: str) -> None:
    """The first call's eigenvalue certificate (λ₀, λ₁ > ((64 n u)² + 64 u) λ₂): a set
    with λ₀/λ₂ at 0.7 of that threshold waits for the flags, one at 1.4 times it does
    not (so halving or doubling the 64 fails); every set the flags call coplanar or
    collinear waits (sets at 1, 2, 8 and 32 times the flags' own threshold n·u in σ₀/σ₂
    and σ₁/σ₂); and the answers are those of one call with every flag, on every sweep
    value of the thin families."""
    from roundoff.methods.compiled._range_solve import solve_batch
    from roundoff.multi._common import centred, shape_flags
    from roundoff.multi.compensated import solve_compensated_newton

    n, u = 6, np.finfo(dt).eps / 2
    thr = (64 * n * u) ** 2 + 64 * u
    rng = np.random.default_rng(11)
    base = rng.uniform(-1, 1, (n, 3))
    base -= base.mean(axis=0)

    def squeezed(ratio: float, axes: int) -> np.ndarray:
        """base with its smallest `axes` principal directions scaled so that σ/σ₂ = ratio."""
        _, s, vt = np.linalg.svd(base)
        s2 = s.copy()
        s2[3 - axes :] = ratio * s[0]
        return (base @ vt.T / s * s2) @ vt + 3.0

    sets = [squeezed(np.sqrt(f * thr), 1) for f in (0.7, 1.4)]
    sets += [squeezed(m * n * u, a) for m in (1, 2, 8, 32) for a in (1, 2)]
    st = np.ascontiguousarray(np.array(sets, dtype=dt))
    p = np.array([0.3, -0.2, 1.5])
    rg = np.ascontiguousarray(np.sqrt(((st.astype(float) - p) ** 2).sum(axis=2)).astype(dt))
    N = len(sets)
    up, low = np.empty((N, 3), dt), np.empty((N, 3), dt)
    code, iters = np.zeros(N, np.int8), np.zeros(N, np.int32)
    none = np.zeros(N, bool)
    solve_batch(
        st, rg, np.ones((1, n), dt), none, none, np.zeros((N, 3), dt), up, low, code, iters, True
    )
    assert code[0] == 3 and code[1] != 3
    cop, col, _ = shape_flags(centred(st)[1])
    assert (cop | col)[2:].any()
    assert all(code[i] == 3 for i in np.flatnonzero(cop | col))
    fams = load_multi_families()
    thin = [fams[f] for f in ("m_near_coplanar", "m_near_collinear", "m_lowered_anchor")]
    rows = [f.generate(dt, 4, j, count=15) for f in thin for j in range(len(f.values))]
    st = np.ascontiguousarray(np.concatenate([b.stations for b in rows]))
    rg = np.ascontiguousarray(np.concatenate([b.ranges for b in rows]).astype(st.dtype))
    mine = solve_compensated_newton(st, rg, "range")
    want = _one_call(st, rg)
    assert mine.status.tolist() == want[2].tolist()
    assert np.array_equal(mine.upper, want[0], equal_nan=True)
    assert np.array_equal(mine.lower, want[1], equal_nan=True)
