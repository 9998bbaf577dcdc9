"""The sweep's store on disk: Parquet blocks written atomically, a manifest with each
block's SHA-256 and the code's fingerprint, and a lock against a second writer.

Nothing here measures; :mod:`roundoff.harness.run` decides what to keep.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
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
    "cases/strategies.py",
    "harness/fuzz.py",
    "harness/run.py",
    "harness/store.py",
    "localize/culprits.py",
    "metrics/cost.py",
    "metrics/propagation.py",
}


def code_fingerprint() -> str:
    """A hash of the source of every module a measurement depends on.

    Blocks written by other code are not current, whatever their configuration
    (no stale numbers); modules that only read or render results are left out.

    Returns
    -------
    str
        16 hex digits.
    """
    import hashlib

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root)
        if rel.parts[0] in _NOT_MEASURING or rel.as_posix() in _NOT_MEASURING:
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
