"""Solves per second of every method × precision on 10⁶ generic cases (one core).

Run with ``make bench``: each result's ``extra_info`` holds solves/s and the ratios to
the memory floor and to the Python loop measured in the same run, and a summary table
closes the run. ``trilaterate`` is the whole call (input checks, the kernel, statuses);
``kernel`` the evaluation alone, compiled or in numpy.
"""

from __future__ import annotations

import numpy as np
import pytest

import roundoff
from roundoff import truth
from roundoff.methods import get_method

from .conftest import N, generic_inputs, record, textbook


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("method", roundoff.method_names(expensive=False))
def test_bench_method(benchmark, million, baselines, method, dtype):
    st, rg = (a.astype(dtype) for a in million)
    roundoff.trilaterate(st[:8], rg[:8], method=method, dtype=dtype)  # compile or load
    sol = benchmark.pedantic(
        roundoff.trilaterate,
        args=(st, rg),
        kwargs={"method": method, "dtype": dtype},
        rounds=3,
        iterations=1,
    )
    record(benchmark, baselines, f"trilaterate {method}", dtype, N)
    assert sol.ok.mean() > 0.99


@pytest.mark.parametrize("form", ["compiled", "numpy"])
@pytest.mark.parametrize("method", roundoff.method_names(expensive=False))
def test_bench_kernel(benchmark, million, baselines, method, form):
    m = get_method(method)
    if form == "compiled" and m.reference is None:
        pytest.skip(f"{method} has no compiled kernel")
    fn = m.evaluate if form == "compiled" else m.numpy_form
    n = N if form == "compiled" else N // 4
    st, rg = million[0][:n], million[1][:n]
    fn(st[:8], rg[:8])
    with np.errstate(all="ignore"):
        benchmark.pedantic(fn, args=(st, rg), rounds=3, iterations=1)
    record(benchmark, baselines, f"kernel {method} ({form})", "float64", n)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_bench_manolakis_precomputed(benchmark, million, baselines, dtype):
    st, rg = million
    k = roundoff.precompute(st[0], dtype=dtype)
    rg0 = np.linalg.norm(st[0] - (rg[:, :1] * 0 + [0.3, 0.4, 0.9])[:, None, :], axis=2)
    rg0 = (rg0 + 1e-3 * rg).astype(dtype)
    k.solve(rg0[:8])
    sol = benchmark.pedantic(k.solve, args=(rg0,), rounds=5, iterations=1)
    record(benchmark, baselines, "manolakis precomputed (tracking)", dtype, N)
    assert sol.ok.mean() > 0.99


def test_bench_textbook_python_loop(benchmark):
    n = 20_000
    st, rg = generic_inputs(n, seed=1)
    stl, rgl = st.tolist(), rg.tolist()

    def loop():
        return [textbook(*s, *r) for s, r in zip(stl, rgl, strict=True)]

    out = benchmark.pedantic(loop, rounds=3, iterations=1)
    benchmark.extra_info["solves_per_second"] = n / benchmark.stats["min"]
    ref = roundoff.trilaterate(st[:10], rg[:10], method="frame")
    assert np.allclose([o[0] for o in out[:10]], ref.upper)


def test_bench_exact_truth(benchmark):
    n = 20_000
    st, rg = generic_inputs(n, seed=2)
    res = benchmark.pedantic(truth.solve, args=(st, rg), rounds=3, iterations=1)
    benchmark.extra_info["cases_per_second"] = n / benchmark.stats["min"]
    assert (res.status == 0).all()


def test_bench_exact_truth_with_float64_rounding(benchmark):
    n = 20_000
    st, rg = generic_inputs(n, seed=3)

    def run():
        return truth.solve(st, rg).to_float64_pair()

    benchmark.pedantic(run, rounds=3, iterations=1)
    benchmark.extra_info["cases_per_second"] = n / benchmark.stats["min"]


def test_bench_harness_all_methods_and_precisions(benchmark):
    """Harness throughput on one core: cases/s with every method × precision and κ."""
    from roundoff import harness

    def run():
        return harness.run(["generic"], None, list(harness.PRECISIONS), instances=2000, workers=1)

    table = benchmark.pedantic(run, rounds=2, iterations=1)
    benchmark.extra_info["cases_per_second"] = 2000 / benchmark.stats["min"]
    assert table.num_rows == 2000 * 3 * len(roundoff.method_names(expensive=False))
