"""Solves per second of every method × precision on 10⁶ generic cases (one core).

Run with ``make bench``; each result's ``extra_info`` holds solves/s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import roundoff
from roundoff import truth

from .conftest import N, generic_inputs


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("method", roundoff.method_names(expensive=False))
def test_bench_method(benchmark, million, method, dtype):
    st, rg = (a.astype(dtype) for a in million)
    sol = benchmark.pedantic(
        roundoff.trilaterate,
        args=(st, rg),
        kwargs={"method": method, "dtype": dtype},
        rounds=3,
        iterations=1,
    )
    benchmark.extra_info["solves_per_second"] = N / benchmark.stats["min"]
    assert sol.ok.mean() > 0.99


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_bench_manolakis_precomputed(benchmark, million, dtype):
    st, rg = million
    k = roundoff.precompute(st[0], dtype=dtype)
    rg0 = np.linalg.norm(st[0] - (rg[:, :1] * 0 + [0.3, 0.4, 0.9])[:, None, :], axis=2)
    rg0 = (rg0 + 1e-3 * rg).astype(dtype)
    sol = benchmark.pedantic(k.solve, args=(rg0,), rounds=5, iterations=1)
    benchmark.extra_info["solves_per_second"] = N / benchmark.stats["min"]
    assert sol.ok.mean() > 0.99


def _textbook(p1, p2, p3, r1, r2, r3):
    """What a user writes first: the local frame, one point at a time, in Python."""
    ex = [p2[i] - p1[i] for i in range(3)]
    d = math.sqrt(sum(c * c for c in ex))
    ex = [c / d for c in ex]
    t = [p3[k] - p1[k] for k in range(3)]
    i = sum(ex[k] * t[k] for k in range(3))
    ey = [t[k] - i * ex[k] for k in range(3)]
    n = math.sqrt(sum(c * c for c in ey))
    ey = [c / n for c in ey]
    ez = [
        ex[1] * ey[2] - ex[2] * ey[1],
        ex[2] * ey[0] - ex[0] * ey[2],
        ex[0] * ey[1] - ex[1] * ey[0],
    ]
    j = sum(ey[k] * t[k] for k in range(3))
    x = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
    y = (r1 * r1 - r3 * r3 + i * i + j * j) / (2 * j) - i / j * x
    z = math.sqrt(max(r1 * r1 - x * x - y * y, 0.0))
    up = [p1[k] + x * ex[k] + y * ey[k] + z * ez[k] for k in range(3)]
    lo = [p1[k] + x * ex[k] + y * ey[k] - z * ez[k] for k in range(3)]
    return up, lo


def test_bench_textbook_python_loop(benchmark):
    n = 20_000
    st, rg = generic_inputs(n, seed=1)
    stl, rgl = st.tolist(), rg.tolist()

    def loop():
        return [_textbook(*s, *r) for s, r in zip(stl, rgl, strict=True)]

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
