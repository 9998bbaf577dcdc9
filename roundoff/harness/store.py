"""The sweeps' store on disk: Parquet blocks written atomically, a manifest with each
block's SHA-256, row count and the code's fingerprint, and a lock against a second
writer (:mod:`roundoff.harness.lock`).

Nothing here measures; :mod:`roundoff.harness.run` decides what to keep.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from roundoff.cases import Family
from roundoff.harness.fingerprint import code_fingerprint
from roundoff.harness.lock import Lock, pid_alive
from roundoff.harness.measure import Task
from roundoff.harness.schema import LOCALIZED_SCHEMA, SCHEMA


def checksum(path: Path) -> str:
    """The SHA-256 of a file.

    Parameters
    ----------
    path : Path

    Returns
    -------
    str
        Hex digest.
    """
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write JSON atomically (a temporary file, then a rename).

    Parameters
    ----------
    path : Path
    data : dict
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def read_manifest(path: Path) -> dict[str, Any] | None:
    """The previous sweep's manifest.

    Parameters
    ----------
    path : Path

    Returns
    -------
    dict or None
        None where there is none; an unreadable one is ``{"unreadable": True}``
        (it counts as another configuration).
    """
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {"unreadable": True}
    return data if isinstance(data, dict) else {"unreadable": True}


def remove_stale_tmp(folder: Path, names: Sequence[str] = ()) -> None:
    """Remove the temporary files a killed writer of this store left: ``.<name>.<pid>.tmp``
    for a file the store writes (the manifest, the results, a listed block), of a process
    that is provably gone. Anything else is not the store's and stays.

    Parameters
    ----------
    folder : Path
        The store's folder.
    names : sequence of str
        Block file names (under ``chunks/``) the manifest lists.
    """
    own = {"manifest.json", "results.parquet"}
    for sub, allowed in (("", own), ("chunks", set(names))):
        where = folder / sub if sub else folder
        if where.is_symlink() or not where.is_dir():
            continue
        for p in where.glob(".*.tmp"):
            name, _, pid = p.name[1:-4].rpartition(".")
            if name in allowed and pid.isdigit() and not pid_alive(int(pid)):
                p.unlink(missing_ok=True)


def write_atomically(table: pa.Table, path: Path) -> None:
    """Write a Parquet table atomically: a reader sees the old file or the new one.

    Parameters
    ----------
    table : pyarrow.Table
    path : Path
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)  # atomic on POSIX: a reader sees the old file or the new one


def manifest(
    tasks: list[Task], methods: Sequence[str], precisions: Sequence[str]
) -> dict[str, Any]:
    """The configuration a sweep's blocks belong to.

    Parameters
    ----------
    tasks : list of Task
    methods, precisions : sequence of str

    Returns
    -------
    dict
        Family contents (not paths), methods, precisions, instances, columns,
        task count and the code's fingerprint.
    """

    def content(f: Family) -> str:
        # What the family contains, not the path it was read from.
        d = asdict(f)
        d.pop("source", None)
        return json.dumps(d, sort_keys=True)

    return {
        "families": sorted({content(t.family) for t in tasks}),
        "methods": list(methods),
        "precisions": list(precisions),
        "instances": tasks[0].instances if tasks else None,
        "localize": tasks[0].localize if tasks else False,
        # Blocks written by a version with other columns are not current.
        "columns": (LOCALIZED_SCHEMA if tasks and tasks[0].localize else SCHEMA).names,
        "tasks": len(tasks),
        "code": code_fingerprint(),
    }


#: The manifest's own entries beside the configuration (what a rerun compares is the rest).
_BOOKKEEPING = ("checksums", "rows", "results", "complete")
#: What a store's folder may hold besides its blocks: nothing else is its own.
_OWN = {"manifest.json", "results.parquet", "chunks", ".lock", ".lock.guard"}


class BlockStore:
    """A folder of Parquet blocks that owns only what it wrote: a manifest with the
    configuration, each block's SHA-256 and row count, a lock against a second writer.

    A folder that is not empty and holds no roundoff manifest is refused (it is not a
    store: nothing in it is deleted); ``chunks`` must be a real folder inside it (a
    symlink is refused, so no deletion ever reaches outside); on a change of
    configuration only the files the old manifest lists are removed.

    Parameters
    ----------
    out : Path
        The folder (created; ValueError if it is a file or not a store).
    config : dict
        What the blocks belong to (JSON-serialisable); a different one makes them stale.
    """

    def __init__(self, out: Path, config: dict[str, Any]) -> None:
        if out.is_symlink() and not out.exists():
            raise ValueError(f"{out}: --out is a symlink to nothing ({os.readlink(out)})")
        if out.exists() and not out.is_dir():
            raise ValueError(f"{out}: --out must be a folder, and this is a file")
        self.out = out
        self.chunks = out / "chunks"
        self.manifest = config
        self.sums: dict[str, str] = {}
        self.rows: dict[str, int] = {}
        mpath = out / "manifest.json"
        if out.is_dir() and not mpath.exists():
            foreign = sorted(p.name for p in out.iterdir() if p.name not in _OWN)
            chunks = self.chunks
            if foreign or (chunks.is_dir() and not chunks.is_symlink() and any(chunks.iterdir())):
                shown = ", ".join(foreign[:3]) or "chunks/"
                raise ValueError(
                    f"{out}: not empty and not a roundoff store (no manifest.json; it holds "
                    f"{shown}{', …' if len(foreign) > 3 else ''}); nothing was deleted: "
                    "use an empty or new folder for --out"
                )
        if self.chunks.is_symlink() or (self.chunks.exists() and not self.chunks.is_dir()):
            raise ValueError(
                f"{self.chunks}: a store keeps its blocks in a folder of its own, and this "
                "is a symlink or a file; nothing was deleted"
            )
        out.mkdir(parents=True, exist_ok=True)
        self.lock = Lock(out / ".lock")
        try:
            self.chunks.mkdir(exist_ok=True)
        except BaseException:
            self.lock.release()
            raise

    def _listed(self, previous: dict[str, Any] | None) -> list[str]:
        """The block file names a manifest lists (the only ones the store deletes)."""
        names = (previous or {}).get("checksums", {})
        return [f"{k}.parquet" for k in names if isinstance(k, str) and "/" not in k]

    def kept_blocks(
        self,
        expected: dict[str, int | None],
        resume: bool,
        restart_if_changed: bool,
        notice: Callable[[str], None] | None,
    ) -> dict[str, pa.Table]:
        """The blocks already on disk this run may use, by key.

        Parameters
        ----------
        expected : dict of str to int or None
            Every block's key and its row count (None: the count the manifest recorded).
        resume : bool
            Keep blocks of the same configuration.
        restart_if_changed : bool
            A store of another configuration is emptied (of its listed files) instead of
            refused.
        notice : callable, optional
            Told of each block measured again, and why.

        Returns
        -------
        dict of str to pyarrow.Table
        """
        try:
            mpath = self.out / "manifest.json"
            previous = read_manifest(mpath)
            remove_stale_tmp(self.out, self._listed(previous))
            recorded = dict((previous or {}).get("checksums", {}))
            counts = dict((previous or {}).get("rows", {}))
            config = {k: v for k, v in (previous or {}).items() if k not in _BOOKKEEPING}
            current = resume and previous is not None and config == self.manifest
            if resume and previous is not None and not current and not restart_if_changed:
                raise ValueError(f"{self.out}: --resume with a different sweep configuration")
            done: dict[str, pa.Table] = {}
            if not current:
                # Nothing of another configuration may be taken for this one's data, and
                # nothing the old manifest does not list is the store's to delete.
                for name in self._listed(previous):
                    (self.chunks / name).unlink(missing_ok=True)
                if previous is not None and not previous.get("unreadable"):
                    # results.parquet is the store's own name (never a listed block).
                    if previous.get("results", True):
                        (self.out / "results.parquet").unlink(missing_ok=True)
            else:
                for key, rows in expected.items():
                    p = self.chunks / f"{key}.parquet"
                    if not p.exists():
                        continue
                    want = rows if rows is not None else counts.get(key)
                    why, table = _block_problem(p, recorded.get(key), want)
                    if table is not None:
                        done[key] = table
                        self.sums[key] = recorded[key]
                        self.rows[key] = done[key].num_rows
                    elif notice:
                        notice(f"block {key}: {why}; measuring it again")
            self._write_manifest(complete=False)
            return done
        except BaseException:
            self.lock.release()
            raise

    def record_block(self, key: str, table: pa.Table) -> None:
        """Write one finished block, then its checksum and row count.

        Parameters
        ----------
        key : str
        table : pyarrow.Table
        """
        path = self.chunks / f"{key}.parquet"
        write_atomically(table, path)
        self.sums[key] = checksum(path)
        self.rows[key] = table.num_rows
        self._write_manifest(complete=False)

    def finish(self, table: pa.Table | None, results: bool = True) -> None:
        """Write the final table, then mark the manifest complete.

        Parameters
        ----------
        table : pyarrow.Table or None
            The whole run's rows.
        results : bool
            Write ``results.parquet`` (the blocks concatenated). Without it (a report's
            cache, which reads the blocks) an old one is removed: it would be stale.
        """
        self._results = results and table is not None
        if self._results:
            write_atomically(table, self.out / "results.parquet")
        else:
            (self.out / "results.parquet").unlink(missing_ok=True)
        self._write_manifest(complete=True)

    def close(self) -> None:
        """Release the lock."""
        self.lock.release()

    def _write_manifest(self, complete: bool) -> None:
        kept = (self.sums, self.rows, getattr(self, "_results", True), complete)
        data = {**self.manifest, **dict(zip(_BOOKKEEPING, kept, strict=True))}
        write_json(self.out / "manifest.json", data)


def _block_problem(
    path: Path, recorded: str | None, rows: int | None
) -> tuple[str | None, pa.Table | None]:
    """Why a block on disk may not be used (None where it may), and the block where it
    may (read once: a report's rerun reads some fifteen hundred)."""
    if recorded is None:
        return "no checksum in the manifest (written by another run)", None
    try:
        if checksum(path) != recorded:
            return "checksum differs from the manifest (corrupt or substituted)", None
        t = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        return f"unreadable ({type(exc).__name__})", None
    if rows is None:
        return "no row count in the manifest", None
    if t.num_rows != rows:
        return f"holds {t.num_rows} rows, expected {rows}", None
    return None, t


class SweepStore(BlockStore):
    """A sweep's folder: the blocks kept from before, each new block written as it
    finishes, the final table, all under the lock.

    Parameters
    ----------
    out : Path
        The folder (created; ValueError if it is a file, or not empty and not a store).
    tasks : list of Task
        The sweep's tasks (:func:`roundoff.harness.run.plan`).
    methods, precisions : sequence of str
        Its configuration.
    """

    def __init__(
        self, out: Path, tasks: list[Task], methods: Sequence[str], precisions: Sequence[str]
    ) -> None:
        super().__init__(out, manifest(tasks, methods, precisions))

    def kept(
        self,
        tasks: list[Task],
        resume: bool,
        restart_if_changed: bool,
        notice: Callable[[str], None] | None,
    ) -> dict[str, pa.Table]:
        """The blocks already on disk that this sweep may use, by task key.

        Parameters
        ----------
        tasks : list of Task
        resume : bool
            Keep blocks of the same configuration.
        restart_if_changed : bool
            A folder of another configuration is emptied instead of refused.
        notice : callable, optional
            Told of each block measured again, and why.

        Returns
        -------
        dict of str to pyarrow.Table
            Anything of another configuration is removed first (ValueError on
            ``resume`` without ``restart_if_changed``).
        """
        expected: dict[str, int | None] = {
            t.key: t.cases * len(t.precisions) * len(t.methods) for t in tasks
        }
        return self.kept_blocks(expected, resume, restart_if_changed, notice)

    def record(self, task: Task, table: pa.Table) -> None:
        """Write one finished block and its checksum.

        Parameters
        ----------
        task : Task
        table : pyarrow.Table
            Its rows.
        """
        self.record_block(task.key, table)
