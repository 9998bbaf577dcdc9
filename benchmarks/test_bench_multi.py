"""More than three stations, n = 6 (one core): solves per second of every solver, and
exact truth cases per second per objective. The rates join the summary table."""

from __future__ import annotations

import numpy as np
import pytest

import roundoff
from roundoff import truth
from roundoff.multi import get_multi_method

from .conftest import RESULTS

N_SOLVE = 100_000
N_TRUTH = 2_000


def room(n_cases: int, n: int = 6, seed: int = 3, noise: float = 0.05):
    rng = np.random.default_rng(seed)
    st = rng.uniform(0, 10, (n_cases, n, 3))
    pt = rng.uniform(1, 9, (n_cases, 3))
    rg = np.linalg.norm(st - pt[:, None], axis=2) + noise * rng.standard_normal((n_cases, n))
    return st, np.abs(rg)


def _record(benchmark, cases: int, label: str, dtype: str = "float64", unit: str = "solves"):
    """The rate of the fastest round (cases per second), into the run's extra info and the
    summary table."""
    rate = cases / benchmark.stats["min"]
    benchmark.extra_info[f"{unit}_per_second"] = rate
    RESULTS.append((label, dtype, rate))


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("method", roundoff.multi_method_names())
def test_bench_multilaterate(benchmark, method, dtype):
    m = get_multi_method(method)
    if dtype not in m.compute_dtypes:
        pytest.skip(f"{method} computes in {m.compute_dtypes} only")
    n = 200 if m.per_row else N_SOLVE
    st, rg = room(n)
    sol = benchmark.pedantic(
        roundoff.multilaterate,
        args=(st, rg),
        kwargs={"method": method, "dtype": dtype},
        rounds=3 if not m.per_row else 1,
        iterations=1,
    )
    _record(benchmark, n, f"multilaterate {method} (n=6)", dtype)
    assert sol.ok.mean() > 0.95


#: The weighing solvers that run vectorised (scipy, per row, is left out).
WEIGHING = [
    m
    for m in roundoff.multi_method_names()
    if get_multi_method(m).weighted and not get_multi_method(m).per_row
]


@pytest.mark.parametrize("kind", ["equal", "per-station"])
@pytest.mark.parametrize("method", WEIGHING)
def test_bench_weighted_multilaterate(benchmark, method, kind):
    """With σ given, equal for all stations or every third anchor 5× noisier: the side
    test runs either way, the weights only per station (measured: the same rate, the
    side test 5× the cost of compensated_newton's solve)."""
    st, rg = room(N_SOLVE)
    sigma = 0.01 if kind == "equal" else np.tile([0.01, 0.01, 0.05], 2)
    sol = benchmark.pedantic(
        roundoff.multilaterate,
        args=(st, rg),
        kwargs={"method": method, "sigma": sigma},
        rounds=3,
        iterations=1,
    )
    _record(benchmark, N_SOLVE, f"multilaterate {method} sigma {kind} (n=6)")
    assert (sol.status == 0).mean() > 0.9


@pytest.mark.parametrize("objective", truth.OBJECTIVES)
def test_bench_multi_truth(benchmark, objective):
    st, rg = room(N_TRUTH)
    tr = benchmark.pedantic(
        truth.multilaterate,
        args=(st, rg),
        kwargs={"objective": objective},
        rounds=1,
        iterations=1,
    )
    _record(benchmark, N_TRUTH, f"exact truth {objective} (n=6)", unit="cases")
    assert (tr.status == 0).mean() > 0.99


@pytest.mark.parametrize("n", [6, 25])
def test_bench_default_multilaterate(benchmark, n):
    """The default solver through ``multilaterate`` (input checks, scaling, shape flags
    included), float64, one core, at n = 6 and 25: the rate issue 25 asks for."""
    st, rg = room(N_SOLVE, n=n)
    roundoff.multilaterate(st[:8], rg[:8])
    sol = benchmark.pedantic(roundoff.multilaterate, args=(st, rg), rounds=3, iterations=1)
    _record(benchmark, N_SOLVE, f"multilaterate default (n={n})")
    assert (sol.status == 0).mean() > 0.99


@pytest.mark.parametrize("n", [6, 25])
def test_bench_compensated_newton_kernel(benchmark, n):
    """The compiled kernel alone (the shape flags given), one core: the solver's own rate,
    without multilaterate's input checks and scaling."""
    from roundoff.methods.compiled._range_solve import solve_batch
    from roundoff.multi._common import centred, shape_flags

    st, rg = room(N_SOLVE, n=n)
    cop, col, nor = shape_flags(centred(st)[1])
    nor = np.ascontiguousarray(nor)
    up, lo = np.empty((N_SOLVE, 3)), np.empty((N_SOLVE, 3))
    code, iters = np.zeros(N_SOLVE, np.int8), np.zeros(N_SOLVE, np.int32)
    args = (st, rg, np.ones_like(rg), cop, col, nor, up, lo, code, iters)
    solve_batch(*(a[:8] for a in args))
    benchmark.pedantic(solve_batch, args=args, rounds=3, iterations=1)
    _record(benchmark, N_SOLVE, f"compensated_newton kernel (n={n})")
    assert (code == 0).mean() > 0.99
