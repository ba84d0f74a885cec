"""``die_with_parent``: a worker process that ends when the process that started it dies.

A sweep's local workers are ``spawn``ed processes of a ``ProcessPoolExecutor``. Killed with
SIGKILL, the sweep could not tell them to stop: they finished their body and then waited on
the task queue for ever (each also holding the queue's write end, so they never saw it
close). Each worker now runs :func:`die_with_parent` first: on Linux the kernel sends it
SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``); elsewhere, or when that call
fails, a daemon thread polls the parent's pid every :data:`POLL_S` and ends the process.
The rows a worker computes travel back to the parent, which stores them: nothing is lost by
ending it abruptly.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

__all__ = ["POLL_S", "die_with_parent"]

#: How often the fallback watchdog checks that the parent lives (s).
POLL_S = 0.5

_PR_SET_PDEATHSIG = 1


def _pdeathsig() -> bool:
    """``prctl(PR_SET_PDEATHSIG, SIGKILL)`` for this process; False where unavailable."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _watch(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(POLL_S)
    os._exit(1)


def die_with_parent(parent_pid: int) -> None:
    """Ends this process when ``parent_pid`` (the process that started it) dies. A worker
    pool's initializer: call it first thing in the child."""
    if not _pdeathsig():
        threading.Thread(
            target=_watch, args=(parent_pid,), name="parent-watch", daemon=True
        ).start()
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)
