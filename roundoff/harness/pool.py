"""Worker processes that never outlive the sweep that started them.

A sweep killed with SIGKILL cannot stop its pool: its workers would live on (about
240 MB each) until they noticed. Each worker asks the kernel for SIGTERM when its
parent dies (Linux ``PR_SET_PDEATHSIG``) and, everywhere, watches its parent's PID
once a second and exits when it changes.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

#: Seconds between two looks at the parent (the bound on an orphan's life elsewhere).
WATCH_SECONDS = 1.0
_PR_SET_PDEATHSIG = 1


def _exit_with(parent: int) -> None:
    """A worker's initializer: die with ``parent``."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except OSError:
            pass
    if os.getppid() != parent:  # it died before this worker started
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCH_SECONDS)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="roundoff-parent-watch", daemon=True).start()


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers exit when this process dies.

    Parameters
    ----------
    workers : int
        Processes.

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
    """
    return ProcessPoolExecutor(max_workers=workers, initializer=_exit_with, initargs=(os.getpid(),))
