"""The sweep's store on disk: Parquet blocks written atomically, a manifest with each
block's SHA-256 and the code's fingerprint, and a lock against a second writer.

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


def block_problem(path: Path, recorded: str | None, task: Task) -> str | None:
    """Why a block on disk may not be used for a task.

    Parameters
    ----------
    path : Path
        The block's Parquet file.
    recorded : str or None
        Its checksum in the manifest.
    task : Task

    Returns
    -------
    str or None
        The reason, or None where the block may be used.
    """
    if recorded is None:
        return "no checksum in the manifest (written by another run)"
    try:
        if checksum(path) != recorded:
            return "checksum differs from the manifest (corrupt or substituted)"
        t = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        return f"unreadable ({type(exc).__name__})"
    n = task.count * len(task.precisions) * len(task.methods)
    if t.num_rows != n:
        return f"holds {t.num_rows} rows, expected {n}"
    return None


def remove_stale_tmp(folder: Path) -> None:
    """Remove the temporary files of a killed write (the lock is held: no write of ours runs).

    Parameters
    ----------
    folder : Path
        The sweep's folder.
    """
    for pattern in (".*.tmp", "chunks/.*.tmp"):
        for p in folder.glob(pattern):
            p.unlink(missing_ok=True)


class Lock:
    """An exclusive lock file: a second sweep into the same folder is refused while the
    first runs; a lock left by a killed process (its pid gone) is taken over."""

    def __init__(self, path: Path) -> None:
        self.path = path
        for _ in range(2):
            try:
                fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                if self._holder_alive():
                    raise ValueError(
                        f"{path.parent}: another sweep is writing into this folder "
                        f"(pid {path.read_text().strip() or '?'}); wait for it or use another --out"
                    ) from None
                path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as f:
                f.write(str(os.getpid()))
            return
        raise ValueError(f"{path.parent}: cannot take the sweep lock")

    def _holder_alive(self) -> bool:
        try:
            pid = int(self.path.read_text().strip())
        except (OSError, ValueError):
            return False
        if pid == os.getpid():
            return True
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def release(self) -> None:
        """Remove the lock file."""
        self.path.unlink(missing_ok=True)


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


#: Modules whose code does not change a measurement (reading and rendering results).
_NOT_MEASURING = {
    "analysis",
    "cli",
    "report",
    "cases/strategies",
    "harness/fuzz.py",
    "harness/run.py",
    "harness/store.py",
    "localize/culprits.py",
    "metrics/cost.py",
    "metrics/propagation.py",
}
#: Modules only the multi-station measurement uses (roundoff.harness.multi has its own
#: fingerprint over them): a change there leaves the trilateration sweep current.
MULTI_ONLY = {
    "multi",
    "truth/squared.py",
    "truth/range_ls.py",
    "truth/multistation.py",
    "cases/multistation.py",
    "cases/generators/multi.py",
    "metrics/multistation.py",
    "harness/multi.py",
}


def code_fingerprint(skip: frozenset[str] | set[str] | None = None) -> str:
    """A hash of the source of every module a measurement depends on.

    Blocks written by other code are not current, whatever their configuration
    (no stale numbers); modules that only read or render results are left out.

    Parameters
    ----------
    skip : set of str, optional
        Module paths (or folders) relative to the package left out; default the
        non-measuring ones and :data:`MULTI_ONLY` (the trilateration sweep's hash).

    Returns
    -------
    str
        16 hex digits.
    """
    skip = _NOT_MEASURING | MULTI_ONLY if skip is None else skip
    import hashlib

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root)
        prefixes = {"/".join(rel.parts[: i + 1]) for i in range(len(rel.parts))}
        if prefixes & skip:
            continue
        h.update(str(rel).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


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


class SweepStore:
    """A sweep's folder: the blocks kept from before, each new block written as it
    finishes, the final table, all under the lock.

    Parameters
    ----------
    out : Path
        The folder (created; ValueError if it is a file).
    tasks : list of Task
        The sweep's tasks (:func:`roundoff.harness.run.plan`).
    methods, precisions : sequence of str
        Its configuration.
    """

    def __init__(
        self, out: Path, tasks: list[Task], methods: Sequence[str], precisions: Sequence[str]
    ) -> None:
        if out.exists() and not out.is_dir():
            raise ValueError(f"{out}: --out must be a folder, and this is a file")
        self.out = out
        self.chunks = out / "chunks"
        self.chunks.mkdir(parents=True, exist_ok=True)
        self.manifest = manifest(tasks, methods, precisions)
        self.sums: dict[str, str] = {}
        self.lock = Lock(out / ".lock")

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
        try:
            remove_stale_tmp(self.out)
            mpath = self.out / "manifest.json"
            previous = read_manifest(mpath) if resume else None
            recorded = (previous or {}).pop("checksums", {})
            (previous or {}).pop("complete", None)
            current = previous == self.manifest
            if previous is not None and not current and not restart_if_changed:
                raise ValueError(f"{self.out}: --resume with a different sweep configuration")
            done: dict[str, pa.Table] = {}
            if not current:
                # Nothing of another configuration may be taken for this one's data.
                for old in self.chunks.glob("*.parquet"):
                    old.unlink()
                (self.out / "results.parquet").unlink(missing_ok=True)
            else:
                for t in tasks:
                    p = self.chunks / f"{t.key}.parquet"
                    if not p.exists():
                        continue
                    why = block_problem(p, recorded.get(t.key), t)
                    if why is None:
                        done[t.key] = pq.read_table(p)
                        self.sums[t.key] = recorded[t.key]
                    elif notice:
                        notice(f"block {t.key}: {why}; measuring it again")
            self._write_manifest(complete=False)
            return done
        except BaseException:
            self.lock.release()
            raise

    def record(self, task: Task, table: pa.Table) -> None:
        """Write one finished block and its checksum.

        Parameters
        ----------
        task : Task
        table : pyarrow.Table
            Its rows.
        """
        path = self.chunks / f"{task.key}.parquet"
        write_atomically(table, path)
        self.sums[task.key] = checksum(path)
        self._write_manifest(complete=False)

    def finish(self, table: pa.Table, results: bool = True) -> None:
        """Write the final table, then mark the manifest complete.

        Parameters
        ----------
        table : pyarrow.Table
            The whole sweep's rows.
        results : bool
            Write ``results.parquet`` (the blocks concatenated). Without it (a report's
            cache, which reads the blocks) an old one is removed: it would be stale.
        """
        if results:
            write_atomically(table, self.out / "results.parquet")
        else:
            (self.out / "results.parquet").unlink(missing_ok=True)
        self._write_manifest(complete=True)

    def close(self) -> None:
        """Release the lock."""
        self.lock.release()

    def _write_manifest(self, complete: bool) -> None:
        data = {**self.manifest, "checksums": self.sums, "complete": complete}
        write_json(self.out / "manifest.json", data)
