"""The kernel cache is verified or not used: damaged files, unwritable folders and
concurrent first compiles never crash and never change an answer (bit for bit)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from roundoff.kernels import cache as kernel_cache

# Each probe runs in a fresh process: what it computes, and every KernelCacheWarning.
_PROBE = """
import hashlib, json, os, sys, warnings
import numpy as np
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import roundoff
    from roundoff import cases
    from roundoff.methods import get_method
    out = {}
    for name in sys.argv[1:]:
        for dt in os.environ.get("PROBE_DTYPES", "float64,float32").split(","):
            b = cases.load_families()["needle"].generate(dt, instances=40)
            st, rg = b.stations.astype(dt), b.ranges.astype(dt)
            with np.errstate(all="ignore"):
                gen = get_method(name).evaluate(st, rg)
                sol = roundoff.trilaterate(st, rg, method=name, dtype=dt)
            h = hashlib.sha256()
            for a in (*gen, sol.upper, sol.lower, sol.status):
                h.update(np.ascontiguousarray(a).tobytes())
            out[f"{name}/{dt}"] = h.hexdigest()
from roundoff.kernels.cache import KernelCacheWarning
warned = [str(w.message) for w in caught if issubclass(w.category, KernelCacheWarning)]
print(json.dumps({"digests": out, "warnings": warned}))
"""

METHODS = ("formula12", "compensated")
#: The kernel the compile-from-nothing tests compile: manolakis (three cached kernels, one
#: calling the others) compiles from nothing in 5.8 s, formula12 in 8–10 s, naive in 13 s.
FRESH = "manolakis"


def _probe(env_extra: dict[str, str], *methods: str) -> dict[str, object]:
    env = {**os.environ, **env_extra}
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, *methods],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    result: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


@pytest.fixture(scope="module")
def clean() -> dict[str, str]:
    """The digests of a run on the session's verified cache (the kernels warm)."""
    return _probe({}, *METHODS, FRESH)["digests"]  # type: ignore[return-value]


@pytest.fixture
def copy(tmp_path: Path, clean: dict[str, str]) -> Path:
    """A copy of the session's warm cache folder, under its own NUMBA_CACHE_DIR."""
    from roundoff.kernels import jit

    target = tmp_path / "base" / os.path.basename(jit.CACHE_DIR)
    shutil.copytree(jit.CACHE_DIR, target)
    return target


def _one(folder: Path, pattern: str) -> list[Path]:
    found = sorted(folder.glob(pattern))
    assert found, pattern
    return found


def _truncate(folder: Path) -> list[Path]:
    p = _one(folder, "_shared.formula12_loop-*.1.nbc")[0]
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    return [p]


def _empty(folder: Path) -> list[Path]:
    p = _one(folder, "_shared.formula12_loop-*.2.nbc")[0]
    p.write_bytes(b"")
    return [p]


def _swap_data(folder: Path) -> list[Path]:
    a, b = _one(folder, "_shared.formula12_loop-*.[12].nbc")
    x, y = a.read_bytes(), b.read_bytes()
    a.write_bytes(y)
    b.write_bytes(x)
    return [a, b]


def _swap_index(folder: Path) -> list[Path]:
    a = _one(folder, "_shared.formula12_loop-*.nbi")[0]
    b = _one(folder, "formula12.block-*.nbi")[0]
    x, y = a.read_bytes(), b.read_bytes()
    a.write_bytes(y)
    b.write_bytes(x)
    return [a, b]


def _truncate_index(folder: Path) -> list[Path]:
    p = _one(folder, "_shared.formula12_loop-*.nbi")[0]
    p.write_bytes(p.read_bytes()[:40])
    return [p]


def _flip_digest(folder: Path) -> list[Path]:
    p = _one(folder, "_shared.formula12_loop-*.1.nbc")[0]
    blob = bytearray(p.read_bytes())
    blob[len(kernel_cache.MAGIC) + 3] ^= 0x10
    p.write_bytes(bytes(blob))
    return [p]


def _flip_code(folder: Path) -> list[Path]:
    """One bit of the machine code of the fused compensated kernel (the issue's case:
    status OK with wrong values, or a crash, before the check)."""
    out = []
    for p in _one(folder, "_fused.compensated_fused-*.[12].nbc"):
        blob = bytearray(p.read_bytes())
        elf = blob.find(b"\x7fELF")
        assert elf > 0, p
        at = elf + (len(blob) - elf) // 2  # inside the object code
        blob[at] ^= 0x04
        p.write_bytes(bytes(blob))
        out.append(p)
    return out


DAMAGE = {
    "truncated data file": _truncate,
    "emptied data file": _empty,
    "swapped float32/float64 data files": _swap_data,
    "swapped index files of two kernels": _swap_index,
    "truncated index file": _truncate_index,
    "flipped bit in a digest": _flip_digest,
    "flipped bit in the fused kernel's machine code": _flip_code,
}


@pytest.mark.parametrize("kind", list(DAMAGE))
def test_a_damaged_cache_file_is_one_warning_and_the_answers_do_not_change(
    kind: str, copy: Path, clean: dict[str, str]
) -> None:
    damaged = DAMAGE[kind](copy)
    env = {"NUMBA_CACHE_DIR": str(copy.parent)}
    # The damaged kernel's method only (every damage but the last is formula12's).
    methods = [m for m in METHODS if any(m in p.name for p in damaged)] or ["formula12"]
    want = {k: v for k, v in clean.items() if k.split("/")[0] in methods}
    first = _probe(env, *methods)
    # The warnings say whether the damage was seen when the answers differ.
    assert first["digests"] == want, (kind, first["warnings"])
    warned = first["warnings"]
    assert isinstance(warned, list) and 1 <= len(warned) <= len(damaged), (kind, warned)
    names = {p.name.split(".py3")[0] for p in damaged}
    assert all(any(n in w for n in names) for w in warned), (kind, warned)
    assert all("compiling it again" in w for w in warned)
    # The entry was rewritten: the next process loads it without a word.
    again = _probe(env, *methods)
    assert again == {"digests": want, "warnings": []}, kind


def test_an_unwritable_cache_compiles_without_caching_and_never_beside_the_sources(
    tmp_path: Path, clean: dict[str, str]
) -> None:
    """HOME and NUMBA_CACHE_DIR where no folder can be made (under a plain file: this
    holds even for root, whom permissions do not stop). One warning; the answers are the
    clean ones; nothing is written under the package (numba's __pycache__ fallback)."""
    import roundoff

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    package = Path(roundoff.__file__).resolve().parent
    before = {p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")}
    for env in (
        {"HOME": str(blocker / "home"), "XDG_CACHE_HOME": "", "NUMBA_CACHE_DIR": ""},
        {"NUMBA_CACHE_DIR": str(blocker / "cache")},
    ):
        got = _probe({**env, "PROBE_DTYPES": "float64"}, FRESH)
        assert got["digests"] == {f"{FRESH}/float64": clean[f"{FRESH}/float64"]}
        warned = got["warnings"]
        assert isinstance(warned, list) and len(warned) == 1, warned
        assert "cannot be written" in warned[0] and "without a cache" in warned[0]
    after = {p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")}
    assert after == before


def test_a_cache_that_cannot_be_written_is_still_read_and_never_written() -> None:
    """A folder that can be read but not written (a cache baked into an image): a kernel
    attached with can_write=False compiles, and leaves no file behind."""
    import numba

    from roundoff.kernels import jit

    def read_only_probe(x):  # type: ignore[no-untyped-def]
        return x * 2.0

    d = kernel_cache.attach(numba.njit(**jit.OPTIONS)(read_only_probe), False, True)
    assert isinstance(d._cache, kernel_cache.VerifiedCache)
    assert d(1.5) == 3.0
    assert not list(Path(jit.CACHE_DIR).glob("*read_only_probe*"))
    unusable = kernel_cache.attach(numba.njit(**jit.OPTIONS)(read_only_probe), False, False)
    assert not isinstance(unusable._cache, kernel_cache.VerifiedCache)
    assert kernel_cache.writable(jit.CACHE_DIR) is None


def test_concurrent_first_compiles_share_one_empty_cache(
    tmp_path: Path, clean: dict[str, str]
) -> None:
    """Two processes compiling into one empty folder at once: both answer as a clean run,
    and a third loads what they wrote without a warning."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "PROBE_DTYPES": "float64"}
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _PROBE, FRESH],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for _ in range(2)
    ]
    want = {f"{FRESH}/float64": clean[f"{FRESH}/float64"]}
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-3000:]
        got = json.loads(out.strip().splitlines()[-1])
        assert got == {"digests": want, "warnings": []}
    third = _probe({"NUMBA_CACHE_DIR": str(tmp_path), "PROBE_DTYPES": "float64"}, FRESH)
    assert third == {"digests": want, "warnings": []}


def test_sealed_files_are_bound_to_their_name_and_folder() -> None:
    payload = b"some bytes"
    sealed = kernel_cache._seal("/x/kernels-a", "k.1.nbc", payload)
    assert kernel_cache._unseal("/x/kernels-a", "k.1.nbc", sealed) == payload
    for folder, name in (("/x/kernels-b", "k.1.nbc"), ("/x/kernels-a", "k.2.nbc")):
        with pytest.raises(kernel_cache.CacheDamaged):
            kernel_cache._unseal(folder, name, sealed)
    with pytest.raises(kernel_cache.CacheDamaged):
        kernel_cache._unseal("/x/kernels-a", "k.1.nbc", sealed[:-1])
    # The stored digest covers the name and folder, not the payload alone.
    assert hashlib.sha256(payload).digest() not in sealed


_COUNT_COMPILES = """
import json, sys
import numba.core.dispatcher as D
compiled = []
plain = D.Dispatcher.compile
def compile(self, sig):
    before = sum(self._cache_misses.values())
    out = plain(self, sig)
    if sum(self._cache_misses.values()) > before and self._cache.cache_path:
        compiled.append(self.py_func.__qualname__)
    return out
D.Dispatcher.compile = compile
from roundoff import method_names
from roundoff.harness.run import warm_kernels
warm_kernels(method_names())
print(json.dumps(compiled))
"""


def test_after_the_sessions_warm_up_a_process_compiles_no_kernel() -> None:
    """make test compiles each kernel once (conftest's warm-up): a fresh process running
    every method in every dtype and path loads all of them from the cache."""
    out = subprocess.run(
        [sys.executable, "-c", _COUNT_COMPILES], capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_writers_of_one_entry_never_leave_an_index_naming_another_writers_data(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two writers saving the same kernel at once (two processes compiling it into one
    folder) and a reader: every load returns one writer's whole entry, never an index
    naming the other's data file (it failed the third process's check once in CI). The
    writers are slowed between the data file and the index, where they used to interleave."""
    import threading
    import time

    def cache_file() -> kernel_cache._VerifiedFile:
        return kernel_cache._VerifiedFile(
            cache_path=str(tmp_path), filename_base="probe-1.py311", source_stamp="stamp"
        )

    real = kernel_cache._VerifiedFile._write

    def slow_write(self, name, payload):  # type: ignore[no-untyped-def]
        real(self, name, payload)
        if name.endswith(".nbc"):
            time.sleep(0.002)  # the data file written, its index not yet

    monkeypatch.setattr(kernel_cache._VerifiedFile, "_write", slow_write)
    damaged: list[str] = []

    def writer(tag: int) -> None:
        f = cache_file()
        for i in range(60):
            f.save("key", (tag, i, b"x" * 1000))

    writers = [threading.Thread(target=writer, args=(t,)) for t in (1, 2)]

    def reader() -> None:
        f = cache_file()
        while any(w.is_alive() for w in writers):
            try:
                f.load("key")
            except kernel_cache.CacheDamaged as e:
                damaged.append(str(e))

    threads = [*writers, threading.Thread(target=reader)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert damaged == []
    tag, i, _ = cache_file().load("key")
    assert tag in (1, 2) and i == 59
