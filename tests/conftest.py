"""Shared fixtures: seeded generic batches with their exact truth."""

from __future__ import annotations

import os

# The tests check the kernels themselves: each compiles (or loads) on its first call
# instead of letting the numpy form answer meanwhile (tests/test_background.py checks that
# behaviour in processes of its own). Set before roundoff is imported; inherited by the
# subprocesses the tests start.
os.environ["ROUNDOFF_COMPILE"] = "wait"

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from roundoff import cases, truth


@dataclass(frozen=True)
class Reference:
    stations: np.ndarray[Any, Any]  # rounded to dtype
    ranges: np.ndarray[Any, Any]
    exact: truth.ExactSolution
    dtype: str


def reference(family: str, dtype: str, instances: int) -> Reference:
    batch = cases.load_families()[family].generate(dtype, instances=instances)
    st = batch.stations.astype(dtype)
    return Reference(st, batch.ranges, truth.solve(st, batch.ranges, dtype=dtype), dtype)


@pytest.fixture(scope="session", params=["float32", "float64"])
def generic(request: pytest.FixtureRequest) -> Reference:
    return reference("generic", request.param, 3000)


@pytest.fixture(scope="session")
def generic32() -> Reference:
    return reference("generic", "float32", 3000)


# Hypothesis: reproducible in CI (derandomized, no deadline: the exact truth is
# slow on its first call), randomized locally with HYPOTHESIS_PROFILE=dev.
# Counterexamples found are kept as explicit @example cases in the tests.
import os  # noqa: E402

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.register_profile(
    "dev", deadline=None, max_examples=300, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


# One quick report for every test that reads one (session scope; under pytest-xdist the
# tests that use it share the group "quick_report", so one worker builds it once). It
# includes a user's solver, and a second, independent run of the same command (without
# figures) in a subprocess with numpy's dispatched SIMD features turned off is started
# beside it: the two must agree outside the Cost section (tests/test_reproducible.py).
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
USER_SOLVER = "examples.my_solver:solve"


def quick_report_args(out: Path, figures: bool = True) -> list[str]:
    return [
        "report",
        "--quick",
        *([] if figures else ["--no-figures"]),
        "--method",
        USER_SOLVER,
        "--out",
        str(out / "rep"),
        "--run-dir",
        str(out / "run"),
    ]


def widest_dispatched_features() -> list[str]:
    """The SIMD features numpy dispatches to on this CPU (baseline excluded)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


@dataclass
class QuickReports:
    here: Path  # in this process, this machine's SIMD level
    other: Path  # in a subprocess, the dispatched SIMD features off
    other_log: str
    other_code: int
    disabled: list[str]


@pytest.fixture(scope="session")
def quick_reports(tmp_path_factory: pytest.TempPathFactory) -> QuickReports:
    from roundoff.cli import main

    base = tmp_path_factory.mktemp("quick")
    disabled = widest_dispatched_features()
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=" ".join(disabled))
    code = "import sys; from roundoff.cli import main; sys.exit(main(sys.argv[1:]))"
    other = subprocess.Popen(
        # Without figures: the comparison reads the numbers (README.md), and drawing is a
        # third of a quick report's time.
        [sys.executable, "-c", code, *quick_report_args(base / "other", figures=False)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert main(quick_report_args(base / "here")) == 0
        log, _ = other.communicate(timeout=900)
    finally:
        if other.poll() is None:
            other.kill()
    return QuickReports(
        base / "here" / "rep", base / "other" / "rep", log, other.returncode, disabled
    )


# Compile every kernel once, before pytest-xdist starts its workers: two processes
# split the methods and the multi-station kernels by their measured compile times
# (about 110 s of compiling on an empty cache, ~55 s on 2 cores), and every worker then
# loads the kernels from the on-disk cache instead of compiling them again itself. The
# small block helpers every block kernel calls may be compiled by both processes at once
# (a second or so; the cache keeps one). With the cache warm (`make test` warms it while
# the linters run) this costs about 2 s.
def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config, "workerinput") or os.environ.get("ROUNDOFF_NO_WARMUP"):
        return  # an xdist worker (the controller warmed the cache), or asked not to
    from roundoff.harness.run import warm_in_processes

    warm_in_processes(2)
