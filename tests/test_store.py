"""Stores own only what they wrote; the lock is taken once; workers die with the sweep."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from roundoff import harness
from roundoff.cases import load_families
from roundoff.cases.multistation import load_multi_families
from roundoff.harness.lock import Lock
from roundoff.harness.multi import run_multi
from roundoff.harness.store import checksum, remove_stale_tmp


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _sweep(out: Path, **kw: object) -> object:
    fam = load_families()["generic"]
    return harness.run([fam], ["formula12"], ["float64"], instances=4, out=out, workers=1, **kw)


def test_a_sweep_refuses_a_non_empty_folder_that_is_not_a_store(tmp_path: Path) -> None:
    out = tmp_path / "mine"
    (out / "chunks").mkdir(parents=True)
    (out / "chunks" / "precious.parquet").write_bytes(b"x")
    (out / "results.parquet").write_bytes(b"y")
    with pytest.raises(ValueError, match=r"not a roundoff store.*nothing was deleted"):
        _sweep(out)
    assert (out / "chunks" / "precious.parquet").read_bytes() == b"x"
    assert (out / "results.parquet").read_bytes() == b"y"
    # An empty folder is fine, and becomes a store.
    empty = tmp_path / "empty"
    empty.mkdir()
    _sweep(empty)
    assert (empty / "manifest.json").exists()


def test_a_symlinked_chunks_folder_is_refused_and_its_target_untouched(tmp_path: Path) -> None:
    out = tmp_path / "store"
    _sweep(out)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "a.parquet").write_bytes(b"keep")
    for p in (out / "chunks").iterdir():
        p.unlink()
    (out / "chunks").rmdir()
    (out / "chunks").symlink_to(elsewhere)
    with pytest.raises(ValueError, match="symlink"):
        _sweep(out)
    assert (elsewhere / "a.parquet").read_bytes() == b"keep"


def test_a_new_configuration_deletes_only_the_listed_blocks(tmp_path: Path) -> None:
    out = tmp_path / "store"
    _sweep(out)
    listed = sorted((out / "chunks").glob("*.parquet"))
    assert listed
    (out / "chunks" / "not-ours.parquet").write_bytes(b"z")
    (out / "notes.txt").write_text("a researcher's notes")
    fam = load_families()["generic"]
    harness.run([fam], ["formula12"], ["float32"], instances=4, out=out, workers=1)
    assert (out / "chunks" / "not-ours.parquet").read_bytes() == b"z"
    assert (out / "notes.txt").read_text() == "a researcher's notes"
    now = json.loads((out / "manifest.json").read_text())["checksums"]
    on_disk = {p.name for p in (out / "chunks").glob("*.parquet")}
    assert on_disk == {f"{k}.parquet" for k in now} | {"not-ours.parquet"}


def test_stale_temporary_files_are_removed_only_when_ours_and_their_writer_gone(
    tmp_path: Path,
) -> None:
    dead, alive = _dead_pid(), os.getpid()
    (tmp_path / "chunks").mkdir()
    ours_dead = tmp_path / f".manifest.json.{dead}.tmp"
    ours_alive = tmp_path / f".manifest.json.{alive}.tmp"
    foreign = tmp_path / f".something.{dead}.tmp"
    block = tmp_path / "chunks" / f".k1.parquet.{dead}.tmp"
    unlisted = tmp_path / "chunks" / f".k2.parquet.{dead}.tmp"
    for p in (ours_dead, ours_alive, foreign, block, unlisted):
        p.write_text("")
    remove_stale_tmp(tmp_path, ["k1.parquet"])
    assert not ours_dead.exists() and not block.exists()
    assert ours_alive.exists() and foreign.exists() and unlisted.exists()


def test_the_multi_station_store_checks_every_block(tmp_path: Path) -> None:
    """Truncated and swapped blocks are measured again, not used; the rerun gives the
    same table; the store is a roundoff store like the sweep's."""
    fams = [load_multi_families()["m_noise"]]
    out = tmp_path / "multi"
    first = run_multi(fams, out, instances=3, precisions=["float64"], workers=1)
    blocks = sorted((out / "chunks").glob("*.parquet"))
    assert len(blocks) >= 3 and (out / "manifest.json").exists()
    blocks[0].write_bytes(blocks[0].read_bytes()[:100])  # truncated
    a, b = blocks[1].read_bytes(), blocks[2].read_bytes()
    blocks[1].write_bytes(b)  # swapped
    blocks[2].write_bytes(a)
    again = run_multi(fams, out, instances=3, precisions=["float64"], workers=1)
    assert repr(again.to_pylist()) == repr(first.to_pylist())  # NaN as NaN
    sums = json.loads((out / "manifest.json").read_text())["checksums"]
    assert all(checksum(out / "chunks" / f"{k}.parquet") == v for k, v in sums.items())
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "x.parquet").write_bytes(b"x")
    with pytest.raises(ValueError, match="not a roundoff store"):
        run_multi(fams, foreign, instances=3, precisions=["float64"], workers=1)


def _take(path: str, trials: int, start, tried, released, won) -> None:  # type: ignore[no-untyped-def]
    """One of the two starts, for every trial: try to take the lock the parent has just
    made stale, count a success, and hold it until both have tried."""
    for _ in range(trials):
        start.wait()  # the parent has written the dead PID
        lock = None
        try:
            lock = Lock(Path(path))
            with won.get_lock():  # two winners must count as two
                won.value += 1
        except ValueError:
            pass
        tried.wait()  # hold (or not) until both have tried: no release in between
        if lock is not None:
            lock.release()
        released.wait()  # before the parent writes the next trial's stale lock


def test_a_stale_lock_is_taken_by_exactly_one_of_two_starts_in_200_trials(
    tmp_path: Path,
) -> None:
    """The same two processes race in every trial (forking a test worker 400 times took
    8.8 s); three barriers per trial keep each trial's race and its count apart."""
    ctx = multiprocessing.get_context("fork")
    dead = _dead_pid()
    path = tmp_path / ".lock"
    trials = 200
    start, tried, released = ctx.Barrier(3), ctx.Barrier(3), ctx.Barrier(3)
    won = ctx.Value("i", 0)
    procs = [
        ctx.Process(target=_take, args=(str(path), trials, start, tried, released, won))
        for _ in range(2)
    ]
    for p in procs:
        p.start()
    counts = []
    try:
        for _ in range(trials):
            path.write_text(str(dead))
            with won.get_lock():
                won.value = 0
            start.wait(30)
            tried.wait(30)
            counts.append(won.value)
            released.wait(30)
    finally:
        for p in procs:
            p.join(30)
            if p.is_alive():
                p.kill()
    assert len(counts) == trials and counts == [1] * trials


def test_an_empty_or_live_lock_is_never_taken_over(tmp_path: Path) -> None:
    path = tmp_path / ".lock"
    path.write_text("")  # a holder between creating the file and writing its PID
    with pytest.raises(ValueError, match="without a readable PID"):
        Lock(path)
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        path.write_text(str(holder.pid))
        with pytest.raises(ValueError, match=f"pid {holder.pid}"):
            Lock(path)
    finally:
        holder.kill()
        holder.wait()
    lock = Lock(path)  # its holder is gone now: taken over
    assert path.read_text() == str(os.getpid())
    lock.release()
    assert not path.exists()


_ORPHANS = """
import time
from roundoff.harness.pool import worker_pool
pool = worker_pool(2)
futures = [pool.submit(time.sleep, 120) for _ in range(2)]
time.sleep(1.5)
print(*[p.pid for p in pool._processes.values()], flush=True)
time.sleep(120)
"""


def test_pool_workers_exit_when_the_sweep_is_killed() -> None:
    parent = subprocess.Popen([sys.executable, "-c", _ORPHANS], stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    workers = [int(p) for p in parent.stdout.readline().split()]
    assert len(workers) == 2
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [w for w in workers if Path(f"/proc/{w}").exists() and _not_zombie(w)]
    assert alive == [], alive


def _not_zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_an_out_folder_reached_through_a_symlink_is_a_store_like_any_other(tmp_path: Path) -> None:
    """--out may be a link to a folder (runs -> /scratch/runs): its own blocks are kept and
    deleted as in a plain folder; only a symlinked chunks/ inside is refused."""
    target = tmp_path / "scratch"
    target.mkdir()
    link = tmp_path / "runs"
    link.symlink_to(target)
    _sweep(link)
    assert (target / "manifest.json").exists() and list((target / "chunks").glob("*.parquet"))
    _sweep(link, resume=True)


def test_a_dangling_out_symlink_is_said_in_one_line(tmp_path: Path) -> None:
    link = tmp_path / "runs"
    link.symlink_to(tmp_path / "gone")
    with pytest.raises(ValueError, match="symlink to nothing"):
        _sweep(link)


def test_the_lock_works_where_the_filesystem_has_no_hard_links(tmp_path: Path, monkeypatch) -> None:
    def no_links(src: object, dst: object) -> None:
        raise PermissionError("hard links not supported")

    monkeypatch.setattr(os, "link", no_links)
    path = tmp_path / ".lock"
    lock = Lock(path)
    assert path.read_text() == str(os.getpid())
    with pytest.raises(ValueError, match="another sweep"):
        Lock(path)
    lock.release()
    assert not path.exists()
