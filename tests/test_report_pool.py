"""A measured report starts one pool of workers for all its parts (the sweeps, the
multi-station sweep, the figures): each new pool's workers would load the kernels again,
and the report waited on them between its parts."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

import pytest

import roundoff.cli.reporting as reporting
from roundoff.cli import main
from roundoff.harness import multi as harness_multi
from roundoff.report import context

# The module, not the function roundoff.harness exports under the same name.
harness_run = importlib.import_module("roundoff.harness.run")


def test_every_part_of_a_measured_report_runs_on_its_one_pool(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    started: list[int] = []
    own = reporting.worker_pool

    def counted(workers: int) -> Any:
        started.append(workers)
        return own(workers)

    def refused(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("a part of the report started a pool of its own")

    given: list[Any] = []

    def multi_sweep(*args: Any, executor: Any = None, **kwargs: Any) -> None:
        # Its measuring is tested elsewhere (tests/test_multi.py); here only where it runs.
        given.append(executor)

    monkeypatch.setattr(reporting, "worker_pool", counted)
    monkeypatch.setattr(reporting, "run_multi", multi_sweep)
    monkeypatch.setattr(harness_run, "worker_pool", refused)
    monkeypatch.setattr(harness_multi, "worker_pool", refused)
    import concurrent.futures

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", refused)
    args = ["report", "--quick", "--family", "cap", "--method", "naive"]
    args += ["--slow-instances", "1", "--multi-instances", "1", "--workers", "2"]
    args += ["--out", str(tmp_path / "rep"), "--run-dir", str(tmp_path / "run")]
    assert main(args) == 0
    assert started == [2]
    assert len(given) == 1 and given[0] is not None
    assert any((tmp_path / "rep" / "figures").glob("cap*.png"))


def test_a_figure_is_drawn_under_the_reports_floating_point_state() -> None:
    """The pool's workers start before the report sets its floating-point state: each
    figure sets it itself (matplotlib's log transforms overflow by design on inf, which
    the cap, far_apex and mixed_magnitudes sweep figures draw)."""
    import numpy as np

    with np.errstate(all="raise"):
        with pytest.raises(FloatingPointError):
            np.exp(np.float64(1000.0))
        assert context._drawn(np.exp, np.float64(1000.0)) == np.inf


def test_an_interrupted_report_drops_the_blocks_still_queued() -> None:
    """Ctrl-C (or an error) inside a report: the pool's queued tasks are cancelled, not
    run to the end first (every finished block is already on disk)."""
    import argparse
    import time

    args = argparse.Namespace(workers=2, method=["naive"])
    begun = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        with reporting._report_pool(args, stored=False) as pool:
            assert pool is not None
            warmed = time.perf_counter()
            for _ in range(40):
                pool.submit(time.sleep, 0.25)  # 10 s of queued work on 2 workers
            raise KeyboardInterrupt
    # The two running and the few already handed to the workers' queue finish; the rest
    # never start.
    assert time.perf_counter() - warmed < 3.0, time.perf_counter() - begun
