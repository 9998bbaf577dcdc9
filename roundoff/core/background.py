"""Compile in the background, answer meanwhile: the first call does not wait.

A compiled kernel takes seconds to compile in a fresh process with an empty cache. Every
kernel has a numpy form that gives the same bits (tests/test_compiled.py), so until a
kernel is ready its caller evaluates the numpy form, while one daemon thread per kernel
and dtype compiles it (numba compiles under its own lock; LLVM runs without the GIL).
ROUNDOFF_COMPILE=wait compiles on the first call instead, in the caller's thread. A fork
waits for the compilations in progress (a child must not inherit a held compiler lock).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Hashable

#: False (ROUNDOFF_COMPILE=wait): every kernel is compiled in the thread that needs it.
BACKGROUND = os.environ.get("ROUNDOFF_COMPILE", "background") != "wait"


class Compiles:
    """Which kernels are ready, which are compiling, which failed in the background."""

    def __init__(self) -> None:
        self._ready: set[Hashable] = set()
        self._started: dict[Hashable, threading.Thread] = {}
        self._failed: set[Hashable] = set()
        self._lock = threading.Lock()

    def ready(self, key: Hashable, prepare: Callable[[], None], wait: bool = False) -> bool:
        """Whether the kernel ``key`` may be called now; if not, its compilation started.

        Parameters
        ----------
        key : hashable
            The kernel and dtype.
        prepare : callable
            Compiles it (or loads it from the cache): a call on a tiny batch.
        wait : bool
            Compile now, in this thread, if needed (True is then returned).

        Returns
        -------
        bool
            False while it compiles: the caller evaluates the numpy form.
        """
        if key in self._ready:
            return True
        if wait and (started := self._started.get(key)) is not None:
            # Already under way in the background: waited for, not done a second time.
            started.join()
            if key in self._ready:
                return True
        if wait or not BACKGROUND or key in self._failed:
            # A background failure is raised here, where the caller sees it.
            prepare()
            self._ready.add(key)
            return True
        with self._lock:
            if key not in self._started:
                thread = threading.Thread(
                    target=self._run, args=(key, prepare), name=f"roundoff-compile-{key}"
                )
                thread.daemon = True
                self._started[key] = thread
                thread.start()
        return key in self._ready

    def _run(self, key: Hashable, prepare: Callable[[], None]) -> None:
        try:
            prepare()
        except BaseException:
            self._failed.add(key)
        else:
            self._ready.add(key)

    def join(self, timeout: float | None = None) -> None:
        """Wait for every background compilation started so far.

        Parameters
        ----------
        timeout : float, optional
            Seconds per thread.
        """
        for thread in list(self._started.values()):
            thread.join(timeout)


#: The one record of the process.
COMPILES = Compiles()

# A process forked while a thread compiles would inherit numba's compiler lock held by a
# thread that does not exist in the child, and hang at its first compile: a fork (a sweep's
# process pool) first waits for the compilations in progress.
os.register_at_fork(before=COMPILES.join)
