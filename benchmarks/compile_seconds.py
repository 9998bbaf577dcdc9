"""Seconds of compiling per kernel group: ``python -m benchmarks.compile_seconds``.

The weights of :data:`roundoff.harness.run._COMPILE_SECONDS` (how the warm-up splits the
kernels between processes) come from this table. Each name is warmed alone, in a process
of its own, on a cache that already holds the block helpers every block kernel shares
(warmed first, not counted); the time is numba's own compile events, summed over the
outermost compiles, so the loading of an already cached kernel does not count.

``python -m benchmarks.compile_seconds [NAME ...]`` (default: every compiled method and the
multi-station kernels).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile

_PROBE = """
import json, sys, time
from numba.core import event

total = [0.0]
depth = [0]
started = []


class Outermost(event.Listener):
    def on_start(self, ev):
        depth[0] += 1
        if depth[0] == 1:
            started.append(time.perf_counter())

    def on_end(self, ev):
        depth[0] -= 1
        if depth[0] == 0:
            total[0] += time.perf_counter() - started.pop()


event.register("numba:compile", Outermost())
from roundoff.harness.run import warm_kernels

warm_kernels(sys.argv[1:])
print(json.dumps(total[0]))
"""


def compile_seconds(name: str, base: str) -> float:
    """Seconds numba spends compiling ``name``'s kernels on a copy of the cache ``base``."""
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.path.join(tmp, "cache")
        shutil.copytree(base, cache)
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "ROUNDOFF_COMPILE": "wait"}
        out = subprocess.run(
            [sys.executable, "-c", _PROBE, name], env=env, capture_output=True, text=True
        )
        out.check_returncode()
        return float(json.loads(out.stdout.strip().splitlines()[-1]))


def main(names: list[str]) -> None:
    from roundoff import method_names
    from roundoff.harness.run import MULTI_KERNELS, kernel_shares

    names = names or [m for g in kernel_shares([*method_names(), MULTI_KERNELS], 1) for m in g]
    with tempfile.TemporaryDirectory() as tmp:
        base = os.path.join(tmp, "base")
        os.makedirs(base)
        # The shared block helpers, compiled once into the base cache (formula12 uses them).
        subprocess.run(
            [sys.executable, "-c", _PROBE, "formula12"],
            env={**os.environ, "NUMBA_CACHE_DIR": base, "ROUNDOFF_COMPILE": "wait"},
            capture_output=True,
            check=True,
        )
        print("| kernels | compile seconds (one core, empty cache) |")
        print("|---|---|")
        for name in names:
            # formula12 is measured on an empty cache: it brings the helpers itself.
            if name == "formula12":
                with tempfile.TemporaryDirectory() as empty:
                    seconds = compile_seconds(name, empty)
            else:
                seconds = compile_seconds(name, base)
            print(f"| {name} | {seconds:.1f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
