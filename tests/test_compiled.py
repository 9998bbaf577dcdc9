"""The compiled kernels (issue 16): bit for bit their numpy forms on every family and
dtype, float32 arithmetic throughout the float32 kernels, one source for the generated
expansions, and a clear message without numba."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import roundoff
from roundoff import cases
from roundoff.kernels import signs
from roundoff.methods import get_method, method_names
from roundoff.methods.registry import load_fused, load_kernel

COMPILED = [m for m in method_names() if get_method(m).reference is not None]
FAMILIES = cases.load_families()


def _same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise: the same bits (so -0.0 ≠ +0.0), or both NaN (payloads are not data)."""
    if a.dtype.kind != "f":
        return a == b
    view = np.int32 if a.dtype == np.float32 else np.int64
    return (a.view(view) == b.view(view)) | (np.isnan(a) & np.isnan(b))


def _inputs(family: str, dtype: str, compute: str) -> tuple[np.ndarray, np.ndarray]:
    batch = FAMILIES[family].generate(dtype, instances=24)
    return batch.stations.astype(dtype).astype(compute), batch.ranges.astype(compute)


def test_the_compiled_methods_are_every_evaluation_but_numpy_det_and_lsq():
    assert set(COMPILED) == set(method_names()) - {"numpy_det", "lsq", "lsq_linear"}


@pytest.mark.parametrize("method", COMPILED)
def test_kernel_is_bit_for_bit_its_numpy_form_on_every_family(method):
    m = get_method(method)
    groups = 0
    for family, fam in FAMILIES.items():
        for dtype in fam.dtypes:
            computes = [dtype] + (["float64"] if dtype == "float32" else [])
            for compute in computes:
                st, rg = _inputs(family, dtype, compute)
                with np.errstate(all="ignore"):
                    want = m.numpy_form(st, rg)
                got = m.evaluate(st, rg)
                for name, a, b in zip(("upper", "lower", "status"), want, got, strict=True):
                    assert b.dtype == a.dtype, (family, compute, name)
                    same = _same(np.asarray(a), np.asarray(b))
                    assert same.all(), (family, dtype, compute, name, int((~same).sum()))
                groups += 1
    assert groups >= 2 * len(FAMILIES)


ONE_PASS = [m for m in COMPILED if load_fused(get_method(m)) is not None]


def test_the_block_kernels_have_a_one_pass_trilaterate():
    assert set(ONE_PASS) == {"naive", "formula12", "kahan", "frame", "stable", "compensated"}


def _planted(st: np.ndarray, rg: np.ndarray, rng: np.random.Generator) -> tuple:
    """A batch with every kind of case the one pass must leave to the general path,
    planted at random rows: NaN, inf, a negative range, -0.0 ranges, coincident and
    collinear stations, a tiny case, a huge one, one whose answer is beyond the dtype."""
    st, rg = st.copy(), rg.copy()
    rows = rng.permutation(len(rg))[:9]
    if len(rows) < 9:
        return st, rg
    rg[rows[0], rng.integers(3)] = np.nan
    st[rows[1], rng.integers(3), rng.integers(3)] = -np.inf
    rg[rows[2], rng.integers(3)] = -rg[rows[2]].max()
    rg[rows[3]] = -0.0
    st[rows[4], 2] = st[rows[4], 0]
    st[rows[5], 2] = 2 * st[rows[5], 1] - st[rows[5], 0]
    tiny = np.finfo(st.dtype).tiny
    st[rows[6]] *= tiny
    rg[rows[6]] *= tiny
    big = float(np.finfo(st.dtype).max)
    st[rows[7]] *= big / 4
    # Stations in the plane x = 0.8 max, the point at x = 1.1 max: finite input whose
    # upper branch overflows (the collinearity filter's magnitudes overflow first, so
    # the case goes to the general path, which flags OVERFLOW).
    far = np.array([[0.8, 0.0, 0.0], [0.8, 0.1, 0.0], [0.8, 0.0, 0.1]]) * big
    st[rows[8]] = far
    rg[rows[8]] = np.linalg.norm(far / big - [1.1, 0.0, 0.0], axis=1) * big
    return st, rg


@pytest.mark.parametrize("method", ONE_PASS)
def test_one_pass_trilaterate_is_bit_for_bit_the_general_path(method):
    """The one pass (screening, block kernel, finishing) answers every case as the general
    path does, on every family and dtype with bad cases planted among good ones."""
    from roundoff.api.solve import _general
    from roundoff.core.inputs import shaped
    from roundoff.core.solution import decisive_length

    m = get_method(method)
    rng = np.random.default_rng(abs(hash(method)) % 2**32)
    slow_seen = 0
    for family, fam in FAMILIES.items():
        for dtype in fam.dtypes:
            with np.errstate(all="ignore"):
                st, rg = _planted(*_inputs(family, dtype, dtype), rng)
            dt = np.dtype(dtype)
            got = roundoff.trilaterate(st, rg, method=method, dtype=dtype)
            want = _general(m, *shaped(st, rg), dt, dt)
            _, slow = load_fused(m)(st, rg, decisive_length(m.degree, dt))
            slow_seen += int(slow.sum())
            for name in ("upper", "lower", "status"):
                a, b = getattr(want, name), getattr(got, name)
                assert b.dtype == a.dtype, (family, dtype, name)
                same = _same(a, b)
                assert same.all(), (family, dtype, name, int((~same).sum()))
    assert slow_seen > 0  # the planted cases did reach the general path


def test_manolakis_tracking_kernel_is_bit_for_bit_the_numpy_tracking_path():
    from roundoff.api import precomputed

    for family in ("generic", "near_plane", "needle", "near_overflow_f64", "all_subnormal_f32"):
        fam = FAMILIES[family]
        for dtype in fam.dtypes:
            batch = fam.generate(dtype, instances=40)
            k = roundoff.precompute(batch.stations[0], dtype=dtype)
            rg = batch.ranges.astype(dtype)
            with np.errstate(all="ignore"):
                want = precomputed._solve_fixed(k, rg)
            got = precomputed._solve_tracking(k, rg)
            for a, b in zip(want, got, strict=True):
                assert _same(np.asarray(a), np.asarray(b)).all(), (family, dtype)


def test_degeneracy_filter_compiled_decides_as_in_numpy():
    from roundoff.kernels.signs_compiled import certainly_not_collinear

    for family in ("collinear", "needle", "generic", "all_subnormal_f64", "near_overflow_f32"):
        fam = FAMILIES[family]
        for dtype in fam.dtypes:
            st = fam.generate(dtype, instances=60).stations.astype(dtype)
            np.testing.assert_array_equal(
                certainly_not_collinear(st), signs.filter_decides_numpy(st)
            )


#: The kernels of a method's float32 path where that is not its batch loop: certified's
#: float32 data run through ``loop_float32``, which also holds the float64 stage (float64
#: arithmetic by design, docs/certified.md#the-float64-stage); its float32 fast path is the
#: block kernel.
FLOAT32_PATH = {"certified": ("block",)}


def _recorded_float32_ir(method: str) -> str:
    """The LLVM IR of a method's float32 batch loop and, for a block kernel, of
    trilaterate's one pass (screening, finishing), as recorded in the verified cache when
    they were compiled (numba cannot show the code of a kernel loaded from its cache)."""
    from roundoff.harness.run import warm_kernels
    from roundoff.kernels import cache, jit

    warm_kernels([method])  # loaded from the session's cache, compiled only if missing
    kernel = load_kernel(method)
    module = sys.modules[kernel.__module__]
    entries = cache.entries(jit.CACHE_DIR)
    recorded = cache.recorded_ir(jit.CACHE_DIR)
    ir = ""
    for name in FLOAT32_PATH.get(method, ("loop", "fused")):
        if not hasattr(module, name):
            continue
        if name == "fused":
            load_fused(get_method(method))
        base = getattr(module, name)._cache._impl.filename_base
        data = [d for b, sig, d in entries if b == base and sig.startswith("(Array(float32")]
        assert len(data) == 1 and data[0] in recorded, (method, name, base)
        ir += recorded[data[0]]
    return ir


#: Divisions each float32 loop must have in vector form, at least.
VECTOR_DIVISIONS = {
    "stable": 9,
    "compensated": 9,
    "kahan": 8,
    "frame": 4,
    "naive": 3,
    "formula12": 3,
}


def test_float32_kernels_compute_in_float32():
    """The float32 kernels' LLVM code has float32 arithmetic and no float64 arithmetic at
    all (a Python float literal would have widened it)."""
    import re

    for method in COMPILED:
        ir = _recorded_float32_ir(method)
        # Scalar or vector (<4 x double>: several cases at once) operations alike.
        float32_ops = len(re.findall(r"\b(fadd|fsub|fmul|fdiv) (<\d+ x )?float\b", ir))
        float64_ops = re.findall(
            r"\b(?:fadd|fsub|fmul|fdiv|frem) (?:<\d+ x )?double\b|sqrt\.(?:v\d+)?f64", ir
        )
        assert float32_ops > 20, (method, float32_ops)
        assert float64_ops == [], (method, float64_ops)
        # The block kernels' loop has no branch nor call left: the compiler runs it on
        # several cases at once (their divisions in vector form: the frame's nine, ...).
        divisions = VECTOR_DIVISIONS.get(method, 0)
        found = len(re.findall(r"\bfdiv <\d+ x float>", ir))
        assert found >= divisions, (method, found)


def test_a_float64_literal_in_a_float32_kernel_would_be_seen():
    """The IR check above can fail: a float64 constant shows up as double arithmetic."""
    import re

    import numba

    from roundoff.kernels import jit

    def widened(x):  # type: ignore[no-untyped-def]
        return x * 0.1  # a float64 literal: the float32 product is widened

    d = numba.njit(**jit.OPTIONS)(widened)
    d(np.float32(1.0))
    ir = d.inspect_llvm(d.signatures[0])
    assert re.findall(r"\bfmul (?:<\d+ x )?double\b", ir)


@pytest.mark.parametrize("method", COMPILED)
def test_float32_kernel_answers_differ_from_the_float64_twin(method):
    st, rg = _inputs("needle", "float32", "float32")
    kernel = load_kernel(method)
    out32 = kernel(st, rg)
    out64 = kernel(st.astype(np.float64), rg.astype(np.float64))
    assert out32.upper.dtype == np.float32 and out64.upper.dtype == np.float64
    ok = (out32.status == 0) & (out64.status == 0)
    assert ok.any()
    assert (out32.upper[ok].astype(np.float64) != out64.upper[ok]).any()


def test_generated_expansions_are_regenerated_from_the_numpy_code():
    from pathlib import Path

    from roundoff.methods.compiled import _codegen

    path = Path(_codegen.__file__).with_name("_cayley_menger.py")
    assert path.read_text() == _codegen.source(), (
        "regenerate: python -c 'from roundoff.methods.compiled._codegen import source; "
        'print(source(), end="")\' > roundoff/methods/compiled/_cayley_menger.py'
    )


def test_without_numba_a_compiled_method_says_so_in_one_line():
    code = (
        "import sys; sys.modules['numba'] = None\n"
        "import numpy as np, roundoff\n"
        "st = np.array([[0., 0, 0], [4, 0, 0], [0, 4, 0]]); rg = np.sqrt([17., 17, 17])\n"
        "try:\n"
        "    roundoff.trilaterate(st, rg, method='stable')\n"
        "except RuntimeError as e:\n"
        "    print('RuntimeError:', e)\n"
        "m = roundoff.get_method('stable')\n"
        "print(m.numpy_form(st[None], rg[None]).upper.tolist())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    first, second = out.stdout.splitlines()
    assert first.startswith("RuntimeError: method 'stable' runs as a numba-compiled kernel")
    assert "pip install numba" in first
    np.testing.assert_allclose(eval(second)[0], [2.0, 2.0, 3.0])


def test_import_roundoff_does_not_import_numba():
    code = "import sys, roundoff; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "False"


_CACHE_PROBE = """
import sys
import numpy as np
from roundoff import cases
from roundoff.methods import get_method
batch = cases.load_families()["needle"].generate("float64", instances=30)
st, rg = batch.stations, batch.ranges
bad = 0
for name in sys.argv[1:]:
    m = get_method(name)
    with np.errstate(all="ignore"):
        want = m.numpy_form(st, rg)
    got = m.evaluate(st, rg)
    for a, b in zip(want, got):
        bad += int(((a != b) & ~(np.isnan(a) & np.isnan(b))).sum()) if a.dtype.kind == "f" else 0
print(bad)
"""


def test_the_two_frame_kernels_never_share_a_cache_entry():
    """stable and compensated are one loop compiled over two arithmetics: loaded from the
    disk cache (the session's, warm) in either order, each is still its own numpy form."""
    for order in (["stable", "compensated"], ["compensated", "stable"], ["stable"]):
        out = subprocess.run(
            [sys.executable, "-c", _CACHE_PROBE, *order],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == "0", (order, out.stdout)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_branch_free_exponent_helpers_are_exact_everywhere(dtype):
    """exp2i is np.ldexp(1, k) for every k (normal, subnormal, 0 and inf beyond), and
    frexp_exponent is math.frexp's exponent for every positive finite value, subnormals
    included: the frame kernels' scaling is exact however far out a case is."""
    import math

    from roundoff.kernels.jit import exp2i, frexp_exponent, kernel

    @kernel
    def powers(ks, x):
        out = np.empty(ks.size, dtype=x.dtype)
        for i in range(ks.size):
            out[i] = exp2i(ks[i], x[0])
        return out

    @kernel
    def exponents(ms):
        out = np.empty(ms.size, dtype=np.int64)
        for i in range(ms.size):
            out[i] = frexp_exponent(ms[i])
        return out

    ks = np.arange(-1200, 1200)
    with np.errstate(over="ignore"):
        want = np.ldexp(dtype(1), ks).astype(dtype)
    got = powers(ks, np.ones(1, dtype))
    assert got.dtype == dtype
    assert np.array_equal(got, want)
    info = np.finfo(dtype)
    rng = np.random.default_rng(5)
    lo, hi = np.log2(float(info.smallest_subnormal)), np.log2(float(info.max))
    ms = np.exp2(rng.uniform(lo, hi, 4000)).astype(dtype)
    ms = np.concatenate([ms, [info.smallest_subnormal, info.tiny, info.max, 1, 0.5]]).astype(dtype)
    ms = ms[(ms > 0) & np.isfinite(ms)]
    assert np.array_equal(exponents(ms), [math.frexp(float(m))[1] for m in ms])


def test_the_kernel_cache_folder_changes_with_any_source_compiled_code_uses(tmp_path):
    """numba checks a cached kernel against its own file only; the cache folder is keyed
    by all the files compiled code depends on, so an edit of a callee's file (here the
    plain arithmetic the stable loop is compiled over) never loads stale machine code."""
    import shutil
    from pathlib import Path

    from roundoff.kernels import jit

    package = Path(jit.__file__).resolve().parents[1]
    copy = tmp_path / "roundoff"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = jit._kernel_sources_digest(copy)
    assert before == jit._kernel_sources_digest(package)
    (copy / "report" / "render.py").write_text("# not compiled code\n")
    assert jit._kernel_sources_digest(copy) == before
    plain = copy / "methods" / "compiled" / "_plain.py"
    plain.write_text(plain.read_text().replace("return a * b", "return b * a"))
    assert jit._kernel_sources_digest(copy) != before
    assert jit._versioned_cache_dir().endswith(f"kernels-{before}")
