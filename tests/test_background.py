"""The first call does not wait for a compile: the numpy form answers, the same bits."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import roundoff
from roundoff.core import background
from roundoff.core.background import Compiles

_FIRST_CALL = """
import json, time
t0 = time.perf_counter()
import numpy as np
import roundoff
from roundoff.core.background import COMPILES
DEFAULT = roundoff.api.solve.DEFAULT_METHOD
t1 = time.perf_counter()
st = np.array([[0.0, 0, 0], [4, 0, 0], [0, 4, 0.5]]) * 3.7
rg = np.sqrt([17.0, 17.5, 16.25]) * 3.7
out = {"import": t1 - t0}
for dt in ("float64", "float32"):
    c0, w0 = time.thread_time(), time.perf_counter()
    sol = roundoff.trilaterate(st.astype(dt), rg.astype(dt), dtype=dt)
    out[dt] = {
        "wall": time.perf_counter() - w0,
        "cpu": time.thread_time() - c0,
        "kernel_ready": (DEFAULT, dt) in COMPILES._ready,
        "upper": sol.upper.tolist(), "lower": sol.lower.tolist(), "status": int(sol.status),
    }
print(json.dumps(out))
"""


def test_the_first_call_with_an_empty_cache_answers_at_once_with_the_same_bits(tmp_path):
    """A fresh process, an empty cache, background compiling (the default): the first
    trilaterate of the default method returns within 2 s of its own time (thread CPU,
    robust to a loaded machine; wall within 10 s), answered by the numpy form while the
    kernel compiles, bit for bit what the compiled kernel of this session gives."""
    env = {k: v for k, v in os.environ.items() if k != "ROUNDOFF_COMPILE"}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    out = subprocess.run(
        [sys.executable, "-c", _FIRST_CALL], capture_output=True, text=True, timeout=300, env=env
    )
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert roundoff.api.solve.DEFAULT_METHOD == "compensated"
    st = np.array([[0.0, 0, 0], [4, 0, 0], [0, 4, 0.5]]) * 3.7
    rg = np.sqrt([17.0, 17.5, 16.25]) * 3.7
    for dt in ("float64", "float32"):
        first = got[dt]
        assert first["cpu"] < 2.0 and first["wall"] < 10.0, (dt, first)
        assert not first["kernel_ready"], dt  # it did not wait for the compile
        kernel = roundoff.trilaterate(st.astype(dt), rg.astype(dt), dtype=dt)  # compiled
        assert first["status"] == int(kernel.status) == 0
        assert first["upper"] == kernel.upper.tolist(), dt  # bit for bit
        assert first["lower"] == kernel.lower.tolist(), dt


def test_with_compile_wait_the_first_call_runs_the_kernel():
    """ROUNDOFF_COMPILE=wait (the tests' setting): the kernel is ready after the call."""
    code = (
        "import numpy as np, roundoff\n"
        "from roundoff.core.background import COMPILES, BACKGROUND\n"
        "roundoff.trilaterate(np.eye(3), np.ones(3))\n"
        "print(BACKGROUND, ('compensated', 'float64') in COMPILES._ready)\n"
    )
    env = {**os.environ, "ROUNDOFF_COMPILE": "wait"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split() == ["False", "True"]


def test_compiles_answers_false_until_ready_then_true(monkeypatch):
    monkeypatch.setattr(background, "BACKGROUND", True)
    record = Compiles()
    gate = threading.Event()
    calls = []

    def prepare() -> None:
        calls.append(1)
        gate.wait(10)

    assert record.ready("k", prepare) is False
    assert record.ready("k", prepare) is False  # one compile, not two
    gate.set()
    record.join(10)
    assert record.ready("k", prepare) is True
    assert calls == [1]
    assert record.ready("k2", lambda: None, wait=True) is True  # compiled in this thread


def test_waiting_for_a_kernel_loading_in_the_background_joins_it(monkeypatch):
    """The report preloads its timing kernels while it sweeps; the timing's wait then
    waits for that load, it does not load the kernel a second time in its own thread."""
    monkeypatch.setattr(background, "BACKGROUND", True)
    record = Compiles()
    gate = threading.Event()
    threads = []

    def prepare() -> None:
        threads.append(threading.current_thread().name)
        gate.wait(10)

    assert record.ready("k", prepare) is False
    threading.Timer(0.2, gate.set).start()
    assert record.ready("k", prepare, wait=True) is True
    assert threads == ["roundoff-compile-k"]


def test_a_background_failure_is_raised_on_the_next_call(monkeypatch):
    monkeypatch.setattr(background, "BACKGROUND", True)
    record = Compiles()

    def broken() -> None:
        raise RuntimeError("the compiler failed")

    assert record.ready("k", broken) is False
    record.join(10)
    with pytest.raises(RuntimeError, match="the compiler failed"):
        record.ready("k", broken)


def test_without_background_compiles_in_the_callers_thread(monkeypatch):
    monkeypatch.setattr(background, "BACKGROUND", False)
    record = Compiles()
    seen = []
    assert record.ready("k", lambda: seen.append(threading.current_thread().name)) is True
    assert seen == [threading.current_thread().name]


def test_a_fork_waits_for_the_compilations_in_progress(monkeypatch):
    """A sweep's pool forks: the child must not start with a compile half done (numba's
    lock held by a thread it does not have). The fork waits; the child sees it finished."""
    import multiprocessing

    monkeypatch.setattr(background, "BACKGROUND", True)
    record = background.COMPILES
    key = ("test-fork-wait", "float64")

    def slow() -> None:
        time.sleep(0.5)

    assert record.ready(key, slow) is False
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=lambda: queue.put(key in record._ready))
    child.start()
    seen = queue.get(timeout=30)
    child.join(30)
    assert seen is True
