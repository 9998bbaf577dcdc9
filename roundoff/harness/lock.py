"""The store's lock: one writer per folder, never two, never a dead one's forever."""

from __future__ import annotations

import os
from pathlib import Path


def pid_alive(pid: int) -> bool:
    """Whether a process of this id exists (True when unsure: not provably dead).

    Parameters
    ----------
    pid : int

    Returns
    -------
    bool
    """
    if pid <= 0:
        return True
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _link_or_create(tmp: Path, path: Path) -> None:
    """``path`` made to hold this process's PID, atomically: a hard link of ``tmp`` (which
    holds it already); where the filesystem has no hard links, an exclusive create with
    the PID written at once. FileExistsError when ``path`` exists."""
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise
    except OSError:  # no hard links here (some network or FUSE filesystems)
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))


class Lock:
    """An exclusive lock file holding its owner's PID from the moment it exists.

    Taken by hard-linking a file that already holds the PID (atomic: exactly one of any
    number of concurrent takers succeeds, and nobody ever sees an empty lock). A lock
    left by a process that is provably gone is removed under a second, short-lived
    ``flock`` guard (so two takers cannot both remove it and both take it); a lock whose
    PID cannot be read, or whose process exists, is never taken over.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._mine = False
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{id(self)}.tmp")
        tmp.write_text(str(os.getpid()))
        try:
            for _ in range(3):
                try:
                    _link_or_create(tmp, path)
                except FileExistsError:
                    if not self._remove_if_stale():
                        raise ValueError(self._refusal()) from None
                    continue
                self._mine = True
                return
            raise ValueError(self._refusal())
        finally:
            tmp.unlink(missing_ok=True)

    def _holder(self) -> int | None:
        try:
            text = self.path.read_text().strip()
        except FileNotFoundError:
            return 0
        except OSError:
            return None
        return int(text) if text.isdigit() else None

    def _refusal(self) -> str:
        pid = self._holder()
        if pid is None:
            return (
                f"{self.path}: a lock file without a readable PID (not written by this "
                "version, or damaged); remove it if no sweep writes into this folder"
            )
        return (
            f"{self.path.parent}: another sweep is writing into this folder (pid {pid}, "
            f"lock {self.path}); wait for it or use another --out"
        )

    def _remove_if_stale(self) -> bool:
        """Remove the lock if its holder is provably gone; True if the path is free now."""
        import fcntl

        guard = self.path.with_name(self.path.name + ".guard")
        fd = os.open(guard, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            pid = self._holder()
            if pid == 0:
                return True  # released meanwhile
            if pid is None or pid_alive(pid):
                return False
            self.path.unlink(missing_ok=True)
            return True
        finally:
            os.close(fd)  # releases the guard

    def release(self) -> None:
        """Remove the lock file (if it is still this lock's)."""
        if self._mine and self._holder() == os.getpid():
            self.path.unlink(missing_ok=True)
        self._mine = False
