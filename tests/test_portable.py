"""Machine-independent arithmetic (roundoff.core.portable) and the contract that case
generation, the exact truth and the metrics use nothing else.

Three guards: the functions are accurate (against mpmath); the modules that make the
report's numbers contain no call that BLAS, LAPACK or SIMD dispatch could change (a
lint over their syntax tree); and running them with those entry points replaced by
functions that raise goes through (a run-time check of the same contract).
"""

from __future__ import annotations

import ast
import math
from fractions import Fraction
from pathlib import Path
from typing import Any

import mpmath
import numpy as np
import pytest

from roundoff.core import portable

ROOT = Path(__file__).resolve().parents[1] / "roundoff"


def _ulps(got: np.ndarray[Any, Any], ref: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    return np.abs(got - ref) / np.spacing(np.abs(ref))


def test_log_and_log2_within_two_ulps_over_the_whole_range() -> None:
    rng = np.random.default_rng(5)
    x = np.concatenate(
        [np.ldexp(rng.random(3000) + 0.5, rng.integers(-1074, 1024, 3000)), [5e-324, 1e-310]]
    )
    x = x[np.isfinite(x) & (x > 0)]
    with mpmath.workprec(120):
        ln = np.array([float(mpmath.log(mpmath.mpf(float(v)))) for v in x])
        lg = np.array([float(mpmath.log(mpmath.mpf(float(v)), 2)) for v in x])
    assert _ulps(portable.log(x), ln).max() <= 2
    assert _ulps(portable.log2(x), lg).max() <= 2


def test_log2_is_exact_on_powers_of_two_and_answers_special_values() -> None:
    k = np.arange(-1074, 1024)
    np.testing.assert_array_equal(portable.log2(np.ldexp(1.0, k)), k.astype(np.float64))
    out = portable.log2(np.array([0.0, -1.0, np.inf, np.nan]))
    assert out[0] == -np.inf and np.isnan(out[1]) and out[2] == np.inf and np.isnan(out[3])


def test_exp2_and_power_within_two_ulps() -> None:
    rng = np.random.default_rng(6)
    y = rng.uniform(-1020, 1020, 3000)
    with mpmath.workprec(120):
        ref = np.array([float(mpmath.power(2, mpmath.mpf(float(v)))) for v in y])
        t = rng.uniform(-300, 300, 500)
        ref10 = np.array([float(mpmath.power(10, mpmath.mpf(float(v)))) for v in t])
    assert _ulps(portable.exp2(y), ref).max() <= 2
    # 10^t through exp2(t log2 10): the rounding of t·log2 10 (|t log2 10| < 1000)
    # costs up to ~1000 · 2^-53 relative, i.e. a few hundred ulps at the ends.
    assert _ulps(portable.power(10.0, t), ref10).max() <= 1024
    np.testing.assert_array_equal(
        portable.exp2(np.arange(-1074.0, 1024.0)), np.ldexp(1.0, np.arange(-1074, 1024))
    )


def test_sin_cos_within_two_ulps_of_one_up_to_the_limit() -> None:
    rng = np.random.default_rng(7)
    x = np.concatenate(
        [rng.uniform(-10, 10, 3000), rng.uniform(-portable.TRIG_LIMIT, portable.TRIG_LIMIT, 500)]
    )
    with mpmath.workprec(160):
        rs = np.array([float(mpmath.sin(mpmath.mpf(float(v)))) for v in x])
        rc = np.array([float(mpmath.cos(mpmath.mpf(float(v)))) for v in x])
    s, c = portable.sin_cos(x)
    assert np.abs(s - rs).max() <= 2 * 2.0**-53
    assert np.abs(c - rc).max() <= 2 * 2.0**-53
    s, c = portable.sin_cos(np.array([2 * portable.TRIG_LIMIT, np.inf, np.nan]))
    assert np.isnan(s).all() and np.isnan(c).all()


def test_log_spaced_gives_exact_decades_and_exact_ends() -> None:
    assert portable.log_spaced(1e-1, 1e-15, 15) == [float(Fraction(1, 10**k)) for k in range(1, 16)]
    vals = portable.log_spaced(1e6, 1e7, 5)
    assert vals[0] == 1e6 and vals[-1] == 1e7
    assert all(abs(v / 10 ** (6 + i / 4) - 1) < 1e-14 for i, v in enumerate(vals))
    assert portable.log_spaced(3.0, 7.0, 1) == [3.0]


def test_rotations_are_correctly_rounded_rational_rotations() -> None:
    rng = np.random.default_rng(8)
    R = portable.rotations(rng, 2000)
    RtR = (R[:, :, :, None] * R[:, :, None, :]).sum(axis=1)
    assert np.abs(RtR - np.eye(3)).max() <= 4 * 2.0**-53
    det = (
        R[:, 0, 0] * (R[:, 1, 1] * R[:, 2, 2] - R[:, 1, 2] * R[:, 2, 1])
        - R[:, 0, 1] * (R[:, 1, 0] * R[:, 2, 2] - R[:, 1, 2] * R[:, 2, 0])
        + R[:, 0, 2] * (R[:, 1, 0] * R[:, 2, 1] - R[:, 1, 1] * R[:, 2, 0])
    )
    assert np.abs(det - 1).max() <= 8 * 2.0**-53
    # Uniform over SO(3): the trace's mean is 0 (1 + 2 cos θ with the Haar density).
    assert abs(np.trace(R, axis1=1, axis2=2).mean()) < 0.1
    # Same seed, same bits.
    np.testing.assert_array_equal(R, portable.rotations(np.random.default_rng(8), 2000))


def test_rotation_entries_are_the_exact_rationals_rounded_once() -> None:
    rng = np.random.default_rng(9)
    K = portable.QUATERNION_RANGE
    R = portable.rotations(rng, 5)
    rng = np.random.default_rng(9)
    got: list[list[int]] = []
    while len(got) < 5:
        q = rng.integers(-K, K + 1, size=(2 * (5 - len(got)) + 8, 4), dtype=np.int64)
        got += [list(map(int, r)) for r in q if 0 < sum(int(v) ** 2 for v in r) <= K * K]
    for (a, b, c, d), Rk in zip(got[:5], R, strict=True):
        n = a * a + b * b + c * c + d * d
        assert Rk[0, 1] == float(Fraction(2 * (b * c - a * d), n))
        assert Rk[2, 2] == float(Fraction(a * a - b * b - c * c + d * d, n))


def test_normal_has_standard_moments_and_is_reproducible() -> None:
    z = portable.normal(np.random.default_rng(10), (200_000,))
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1) < 0.01
    assert abs((z**4).mean() - 3) < 0.05  # kurtosis of a Gaussian
    np.testing.assert_array_equal(
        z[:10], portable.normal(np.random.default_rng(10), (200_000,))[:10]
    )


def test_singular_values_match_lapack_to_backward_accuracy() -> None:
    rng = np.random.default_rng(11)
    a = rng.uniform(-1, 1, (400, 7, 3))
    a[:200, :, 2] = a[:200, :, 0] + 1e-12 * a[:200, :, 2]  # nearly rank 2
    s, v = portable.singular_values(a)
    ref = np.linalg.svd(a, compute_uv=False)
    # Both are backward stable: each singular value within a few u · σ1 of the other's.
    assert (np.abs(s - ref) / ref[:, :1]).max() <= 8 * 2.0**-53
    # The last right singular vector is the direction a maps to the smallest length.
    assert np.allclose(
        np.linalg.norm((a * v[:, None, :, 2]).sum(axis=2), axis=1), s[:, 2], rtol=1e-6, atol=1e-15
    )


def test_solve_matches_lapack_and_flags_singular_rows() -> None:
    rng = np.random.default_rng(12)
    A = rng.uniform(-1, 1, (300, 3, 3))
    b = rng.uniform(-1, 1, (300, 3))
    A[0] = [[1, 2, 3], [2, 4, 6], [0, 0, 1]]
    x = portable.solve(A, b)
    assert np.isnan(x[0]).all()
    ref = np.linalg.solve(A[1:], b[1:, :, None])[..., 0]
    assert np.allclose(x[1:], ref, rtol=1e-8, atol=1e-8)


def _symmetric_batch(k: int, count: int, seed: int) -> np.ndarray[Any, Any]:
    """Random symmetric k×k matrices with eigenvalues spread over e^±12, some graded,
    some with a double eigenvalue, some indefinite, one zero."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((count, k, k)))
    lam = np.exp(rng.uniform(-12, 12, (count, k)))
    lam[: count // 10, 1] = lam[: count // 10, 0]
    lam[count // 10 : count // 5] *= np.where(np.arange(k) % 2, -1, 1)
    out = (q * lam[:, None, :]) @ np.swapaxes(q, 1, 2)
    out[-1] = 0
    return (out + np.swapaxes(out, 1, 2)) / 2


def _mp_eigenvalues(m: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    with mpmath.workdps(60):
        ev = mpmath.eigsy(mpmath.matrix(m.tolist()))[0]
        return np.array(sorted(float(x) for x in ev))


@pytest.mark.parametrize("k", [3, 4])
def test_symmetric_eigen_is_backward_accurate_against_mpmath(k: int) -> None:
    """Every eigenvalue within 16 u·‖A‖₂ of the exact one (LAPACK's syevd measured 7.4 u
    on the same matrices, Jacobi 12 u), the eigenvectors orthonormal and A·V = V·Λ to
    the same accuracy."""
    A = _symmetric_batch(k, 120, 5 + k)
    lam, V = portable.symmetric_eigen(A)
    ref = np.array([_mp_eigenvalues(m) for m in A])
    top = np.abs(ref).max(axis=1)[:, None]
    u = 2.0**-53
    assert (np.abs(lam - ref) <= 16 * u * top).all()
    assert np.allclose(np.swapaxes(V, 1, 2) @ V, np.eye(k), atol=32 * u)
    resid = np.abs(A @ V - V * lam[:, None, :]).max(axis=(1, 2))
    assert (resid <= 32 * u * top[:, 0]).all()
    lam32, V32 = portable.symmetric_eigen(A.astype(np.float32))
    assert lam32.dtype == np.float32 and V32.dtype == np.float32
    assert (np.abs(lam32 - ref) <= 16 * 2.0**-24 * top).all()
    nan = portable.symmetric_eigen(np.full((1, k, k), np.nan))[0]
    assert np.isnan(nan).all()


def test_lowest_eigenvalue_of_the_iteration_is_backward_accurate() -> None:
    from roundoff.multi.lowest import lowest_eigenvalue

    A = _symmetric_batch(3, 150, 21)
    every = np.array([_mp_eigenvalues(m) for m in A])
    ref, top = every[:, 0], np.abs(every).max(axis=1)
    assert (np.abs(lowest_eigenvalue(A) - ref) <= 16 * 2.0**-53 * top).all()
    assert lowest_eigenvalue(A.astype(np.float32)).dtype == np.float32
    assert np.isnan(lowest_eigenvalue(np.full((2, 3, 3), np.inf))).all()


def test_lstsq_matches_the_exact_least_squares_solution_and_flags_rank() -> None:
    rng = np.random.default_rng(13)
    A = rng.uniform(-1, 1, (60, 6, 3))
    b = rng.uniform(-1, 1, (60, 6))
    A[0, :, 2] = A[0, :, 1]  # rank 2
    A[1, :, 2] = A[1, :, 1] + 1e-9 * rng.uniform(-1, 1, 6)  # nearly rank 2, resolved at 6u
    x, deficient = portable.lstsq(A, b, 6 * 2.0**-52)
    assert deficient.tolist() == [True] + [False] * 59
    for i in range(2, 60):
        with mpmath.workdps(50):
            M = mpmath.matrix(A[i].tolist())
            exact = mpmath.lu_solve(M.T * M, M.T * mpmath.matrix(b[i].tolist()))
        assert np.allclose(x[i], [float(e) for e in exact], rtol=0, atol=1e-13)
    x32, _ = portable.lstsq(A.astype(np.float32), b.astype(np.float32), 6 * 2.0**-23)
    assert x32.dtype == np.float32
    A[2, 0, 0] = np.nan
    x, deficient = portable.lstsq(A, b, 6 * 2.0**-52)
    assert deficient[2] and np.isnan(x[2]).all() and np.isfinite(x[3]).all()


def test_secular_root_is_the_root_of_the_secular_equation() -> None:
    """μ from Newton-from-the-left is the exact root of φ on (−σ_min, ∞) to a few ulps,
    at ordinary scales and at 2^±200 (where w² alone would overflow in float64 at
    2^±400); Beck's hard case (w₀ = 0, φ(−σ₀) ≤ 0) gives −σ₀."""
    from roundoff.multi.eigen import secular_root

    rng = np.random.default_rng(14)
    sig = np.sort(rng.uniform(0.1, 5, (40, 3)), axis=1)
    w = rng.uniform(-3, 3, (40, 3))
    B = rng.uniform(1, 4, 40)
    n = 6
    for k in (0, 200, -200):
        mu = secular_root(np.ldexp(sig, 2 * k), np.ldexp(w, 3 * k), np.ldexp(B, 2 * k), n)
        for i in range(40):
            with mpmath.workdps(50):
                s_, w_, b_ = (list(map(mpmath.mpf, v)) for v in (sig[i], w[i], [B[i]]))

                def phi(m: Any, s_: Any = s_, w_: Any = w_, b_: Any = b_) -> Any:
                    terms = [wj**2 / (4 * (sj + m) ** 2) for sj, wj in zip(s_, w_, strict=True)]
                    return sum(terms) - (b_[0] + 2 * m) / n

                bracket = (-s_[0] + mpmath.mpf(10) ** -30, 100)
                root = mpmath.findroot(phi, bracket, solver="anderson")
            got = math.ldexp(float(mu[i]), -2 * k)
            assert abs(got - float(root)) <= 8 * 2.0**-52 * (abs(float(root)) + sig[i, 2])
    hard = secular_root(np.array([[1.0, 2, 3]]), np.array([[0.0, 0.1, 0.1]]), np.array([5.0]), 6)
    assert hard[0] == -1.0


# --- the contract: no BLAS, LAPACK or dispatched transcendental in these modules ---

#: What makes the report's numbers: case generation, the exact truth, the metrics, the
#: localisation of lost bits, the solvers (three-station and multi-station), and the
#: machine-independent arithmetic itself.
CONTRACT = [
    *sorted((ROOT / "cases").rglob("*.py")),
    *sorted((ROOT / "methods").rglob("*.py")),
    *sorted((ROOT / "multi").rglob("*.py")),
    *sorted((ROOT / "kernels").rglob("*.py")),
    *sorted((ROOT / "api").rglob("*.py")),
    ROOT / "core" / "solution.py",
    *sorted((ROOT / "truth").rglob("*.py")),
    *sorted((ROOT / "metrics").rglob("*.py")),
    *sorted((ROOT / "localize").rglob("*.py")),
    *sorted((ROOT / "core" / "portable").rglob("*.py")),
    *sorted((ROOT / "tracking").rglob("*.py")),
    ROOT / "harness" / "multi.py",
]
#: Not under the contract: hypothesis strategies draw property-test inputs (never a
#: report's); the tracking peers drive FilterPy, whose own arithmetic is BLAS's (they
#: are measured, like any method, and their rows say so).
EXEMPT = {ROOT / "cases" / "strategies", ROOT / "tracking" / "peers.py"}

FORBIDDEN_CALLS = {
    "dot", "vdot", "inner", "outer", "matmul", "tensordot", "einsum", "kron", "cov",
    "corrcoef", "sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh",
    "cosh", "tanh", "arcsinh", "arccosh", "arctanh", "exp", "exp2", "expm1", "log",
    "log2", "log10", "log1p", "logaddexp", "logaddexp2", "power", "float_power", "hypot",
    "cbrt", "logspace", "geomspace", "degrees", "radians", "deg2rad", "rad2deg",
    "normal", "standard_normal", "uniform", "pow", "atan", "atan2", "asin", "acos",
}  # fmt: skip
#: Exponents numpy evaluates exactly or by a correctly rounded operation.
EXACT_EXPONENTS = {0, 1, 2, -1, 0.5}


def _module(path: Path) -> str:
    if ROOT.parent not in path.parents:
        return path.name
    return path.relative_to(ROOT.parent).with_suffix("").as_posix().replace("/", ".")


def _exempt(path: Path) -> bool:
    return any(path == e or e in path.parents for e in EXEMPT)


def _violations(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: list[str] = []
    where = f"{_module(path)}:"
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            base = node.value.id
            if base in {"np", "numpy", "math", "rng"} and node.attr in FORBIDDEN_CALLS:
                out.append(f"{where}{node.lineno} {base}.{node.attr}")
            if base in {"np", "numpy"} and node.attr == "linalg":
                out.append(f"{where}{node.lineno} np.linalg")
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.MatMult):
            out.append(f"{where}{node.lineno} @")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if node.func.attr == "dot" and not (
                isinstance(node.func.value, ast.Name) and node.func.value.id == "portable"
            ):
                out.append(f"{where}{node.lineno} .dot()")
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            base_two = isinstance(node.left, ast.Constant) and node.left.value in (2, 2.0)
            exp = node.right
            if isinstance(exp, ast.UnaryOp) and isinstance(exp.op, ast.USub):
                literal = isinstance(exp.operand, ast.Constant)
                value = -exp.operand.value if literal else None  # type: ignore[attr-defined]
            else:
                literal = isinstance(exp, ast.Constant)
                value = exp.value if literal else None  # type: ignore[attr-defined]
            left = node.left.operand if isinstance(node.left, ast.UnaryOp) else node.left
            ints = isinstance(left, ast.Constant) and type(left.value) is int
            if not (base_two or ints or (literal and value in EXACT_EXPONENTS)):
                out.append(f"{where}{node.lineno} ** {ast.unparse(node)}")
    return out


def test_report_modules_call_no_blas_lapack_or_dispatched_transcendental() -> None:
    files = [p for p in CONTRACT if not _exempt(p)]
    assert len(files) >= 60
    bad = [v for p in files for v in _violations(p)]
    assert not bad, "machine-dependent calls:\n" + "\n".join(bad)


def test_the_lint_catches_each_kind_of_machine_dependent_call(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    for text in (
        "import numpy as np\nx = np.linalg.qr(a)\n",
        "x = a @ b\n",
        "x = np.einsum('ij,ij->i', a, b)\n",
        "x = np.sin(a)\n",
        "x = rng.normal(size=3)\n",
        "x = 10.0 ** a\n",
        "x = a ** 3.0\n",
        "x = a.dot(b)\n",
        "import math\nx = math.log10(a)\n",
    ):
        bad.write_text(text)
        assert _violations(bad), text
    for text in ("x = a ** 2\n", "x = 2.0 ** -b\n", "x = np.sqrt(a)\n", "x = portable.dot(a, b)\n"):
        bad.write_text(text)
        assert not _violations(bad), text


class _Refusing:
    """A Generator whose float draws that depend on the C library refuse."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng

    def __getattr__(self, name: str) -> Any:
        if name in {"normal", "standard_normal", "uniform", "exponential", "gamma"}:
            return _raiser(f"Generator.{name}")
        return getattr(self._rng, name)


def _raiser(name: str) -> Any:
    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError(f"{name} called where results must not depend on the machine")

    return refuse


@pytest.fixture
def no_machine_dependent_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """numpy's BLAS/LAPACK entry points and dispatched transcendentals raise."""
    _refuse_machine_dependent(monkeypatch)


def _refuse_machine_dependent(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in dir(np.linalg):
        if (
            not name.startswith("_")
            and callable(getattr(np.linalg, name))
            and name != "LinAlgError"
        ):
            monkeypatch.setattr(np.linalg, name, _raiser(f"numpy.linalg.{name}"))
    for name in sorted(FORBIDDEN_CALLS & set(dir(np))):
        monkeypatch.setattr(np, name, _raiser(f"numpy.{name}"))
    make = np.random.default_rng
    monkeypatch.setattr(np.random, "default_rng", lambda *a, **k: _Refusing(make(*a, **k)))


def test_generation_truth_and_metrics_run_with_blas_and_transcendentals_refused(
    no_machine_dependent_numpy: None,
) -> None:
    from roundoff import cases, metrics, truth
    from roundoff.cases.multistation import load_multi_families
    from roundoff.core.solution import Solution
    from roundoff.metrics import multistation as mm

    for fam in cases.load_families().values():
        for dt in fam.dtypes:
            b = fam.generate(dt, instances=3)
            st = b.stations.astype(dt)
            ref = truth.solve(st, b.ranges, dtype=dt)
            up, lo = ref.to_float64()
            sol = Solution(
                up.astype(dt),
                lo.astype(dt),
                ref.status.astype(np.uint8),
                "truth",
                np.dtype(dt),
                np.dtype(dt),
            )
            e_u = metrics.error_in_units(sol, ref, st)
            kappa = metrics.condition_number(st, b.ranges, ref)
            S = metrics.coordinate_scale(st, ref)
            metrics.near_boundary(ref, kappa, b.ranges, S)
            metrics.bits_lost(e_u, 24)
            metrics.bits_of_error(sol, ref)
    for mf in load_multi_families().values():
        mb = mf.generate("float64", mf.stations[0], 0, 3)
        mm.crb(mb.stations, mb.point, mb.sigma)
        mm.coplanar_band(mb.stations, 53)
        for objective in ("squared", "range"):
            truth.multilaterate(mb.stations, mb.ranges, objective=objective, dtype="float64")


def test_the_refusing_fixture_really_refuses(no_machine_dependent_numpy: None) -> None:
    with pytest.raises(AssertionError, match=r"numpy\.linalg\.svd"):
        np.linalg.svd(np.eye(3))
    with pytest.raises(AssertionError, match=r"numpy\.sin"):
        np.sin(1.0)
    with pytest.raises(AssertionError, match=r"Generator\.normal"):
        np.random.default_rng(0).normal()
    assert math.isfinite(float(portable.log2(3.0)))


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_det_is_numpys_determinant_up_to_rounding_in_the_same_dtype(dtype):
    rng = np.random.default_rng(13)
    A = rng.uniform(-1, 1, (3000, 5, 5)).astype(dtype)
    A[0, :, 2] = 0  # exactly singular
    A[1, 3] = 2 * A[1, 1]  # exactly singular
    d = portable.det(A)
    assert d.dtype == np.dtype(dtype)
    assert d[0] == 0 and d[1] == 0
    ref = np.linalg.det(A[2:].astype(np.float64))
    # Normwise: |det error| ≲ k u ‖A‖^k; entries are at most 1 in size, k = 5.
    u = float(np.finfo(dtype).eps)
    assert (np.abs(d[2:].astype(np.float64) - ref) <= 64 * u * 5**2.5).all()
    # Triangular matrices of powers of two: the exact product, up to the rounding of
    # numpy's exp-of-log-sum assembly (a few ulps).
    T = np.triu(np.ldexp(1.0, rng.integers(-4, 4, (50, 5, 5)))).astype(dtype)
    exact = np.prod(np.diagonal(T, axis1=1, axis2=2).astype(np.float64), axis=1)
    assert (np.abs(portable.det(T) - exact) <= 8 * u * exact).all()


def test_numpy_det_baseline_runs_in_float32_and_differs_from_its_float64_twin():
    import roundoff
    from roundoff import cases

    b = cases.load_families()["needle"].generate("float32", instances=20)
    st = b.stations.astype(np.float32)
    s32 = roundoff.trilaterate(st, b.ranges, method="numpy_det", dtype="float32")
    s64 = roundoff.trilaterate(
        st, b.ranges, method="numpy_det", dtype="float32", compute_dtype="float64"
    )
    assert s32.upper.dtype == np.float32
    ok = (s32.status == 0) & (s64.status == 0)
    assert ok.any() and (s32.upper[ok] != s64.upper[ok]).any()


def test_every_solver_runs_with_blas_and_transcendentals_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The multi-station solvers and the Python three-station baselines answer with
    numpy.linalg, einsum, dot and the dispatched transcendentals all refusing: their rows
    cannot follow the BLAS kernel. The scipy peers are held to it too (MINPACK, called
    as leastsq calls it, links no BLAS). The compiled kernel best_triple goes through is
    loaded first (numba's loader itself looks numpy's ufuncs up)."""
    import importlib

    import roundoff
    from roundoff.methods.registry import wait_for_kernels

    st = np.array([[[0.0, 0, 0], [4, 0, 0], [0, 3, 0]]] * 2)
    rg = np.sqrt(((st - np.array([1.0, 1.0, 2.0])) ** 2).sum(axis=2))
    for dt in ("float32", "float64"):
        roundoff.trilaterate(st.astype(dt), rg.astype(dt), method="compensated", dtype=dt)
    wait_for_kernels()
    # Imported before the refusal: importing scipy.optimize evaluates numpy.log itself.
    importlib.import_module("scipy.optimize")
    _refuse_machine_dependent(monkeypatch)
    from roundoff.cases.multistation import load_multi_families
    from roundoff.multi import get_multi_method, multi_method_names

    fams = load_multi_families()
    answered = 0
    for fam in ("m_uwb_room", "m_near_coplanar", "m_gnss"):
        mf = fams[fam]
        mb = mf.generate("float64", mf.stations[0], 0, 4)
        for name in multi_method_names():
            for objective in get_multi_method(name).objectives:
                sol = roundoff.multilaterate(
                    mb.stations, mb.ranges, method=name, objective=objective, dtype="float64"
                )
                answered += int(np.isfinite(sol.upper).all(axis=1).sum())
    assert answered > 100
    # lsq_linear starts at the linearized point nearest the origin: off these stations'
    # plane only once the origin is.
    up = [0.0, 0.0, -1.0]
    for method, shift in (("lsq", 0.0), ("lsq_linear", up), ("numpy_det", 0.0)):
        sol = roundoff.trilaterate(st + shift, rg, method=method, dtype="float64")
        assert np.allclose(sol.upper - shift, [1.0, 1.0, 2.0], atol=1e-6), method


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_compiled_lowest_eigenvalue_gives_the_numpy_forms_bits(dtype: Any) -> None:
    """The iteration's answers must not depend on whether its kernel had compiled yet:
    the compiled Jacobi and the numpy one agree bit for bit (graded, indefinite, double
    eigenvalues, zero, huge and non-finite matrices), in the data's dtype."""
    from roundoff.kernels import eigen3
    from roundoff.multi.lowest import EIGEN_SWEEPS, lowest_eigenvalue_numpy

    A = _symmetric_batch(3, 2000, 31).astype(dtype)
    A[3, 0, 1] = A[3, 1, 0] = np.inf
    A[4, 2, 2] = np.nan
    A[5] = np.finfo(dtype).max / 4
    A[6] = np.finfo(dtype).tiny
    compiled = eigen3.lowest_eigenvalue(A, EIGEN_SWEEPS)
    numpy_form = lowest_eigenvalue_numpy(A)
    assert compiled.dtype == numpy_form.dtype == dtype
    np.testing.assert_array_equal(compiled, numpy_form)
    assert np.isnan(compiled[3:5]).all() and np.isfinite(compiled[5:]).all()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_compiled_solve_and_jacobi_give_the_numpy_forms_bits(
    dtype: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """portable.solve and one-sided Jacobi run compiled once their twins are ready; the
    twins must reproduce the numpy forms bit for bit (singular, NaN, inf, zero and
    rank-deficient rows included) so that no answer depends on compile timing."""
    import roundoff.kernels.small_linear  # noqa: F401  (registers the twins)
    from roundoff.core.background import COMPILES
    from roundoff.core.portable import linear

    rng = np.random.default_rng(41)
    A = rng.standard_normal((3000, 3, 3)).astype(dtype)
    b = rng.standard_normal((3000, 3)).astype(dtype)
    A[0], A[1, :, 0], A[3, 0, 0] = 0, np.nan, np.inf
    A[2] = [[1, 2, 3], [2, 4, 6], [0, 0, 1]]
    B = rng.standard_normal((2000, 7, 3)).astype(dtype)
    B[:10, :, 2], B[10] = B[:10, :, 1], 0
    rhs = rng.standard_normal((2000, 7)).astype(dtype)
    dt = np.dtype(dtype)
    for name in ("solve", "one_sided"):
        _, prepare = linear._COMPILED[name]
        assert COMPILES.ready((name, dt.name), lambda p=prepare: p(dt), wait=True)
    fast = (linear.solve(A, b), *linear.singular_values(B), *linear.lstsq(B, rhs, 1e-6))
    assert linear._compiled("solve", dt) is not None
    monkeypatch.setattr(linear, "_COMPILED", {})
    slow = (linear.solve(A, b), *linear.singular_values(B), *linear.lstsq(B, rhs, 1e-6))
    for got, ref in zip(fast, slow, strict=True):
        assert got.dtype == ref.dtype
        np.testing.assert_array_equal(got, ref)
    assert fast[0].dtype == dtype and np.isnan(fast[0][:3]).all()
