"""No orphans: every process the designer starts ends when the process that started it is gone.

Two mechanisms, so that a killed parent (even by SIGKILL, which runs no cleanup) leaves nothing running:

* ``die_with_parent``: Linux's PR_SET_PDEATHSIG (prctl through ctypes). The kernel sends the signal when
  the parent *thread* that forked us ends, so it is only set where that thread is the parent's main
  thread, or a thread that lives as long as the process (the forkserver's).
* ``watch_owner``: a daemon thread that ends this process (``os._exit``) within ``WATCH_EVERY`` s once the
  owner is gone. Gone means: no such process, a zombie (killed, not yet reaped by its own parent: still
  answering ``kill(pid, 0)``), or another process that reuses the number (a different start time).

The process tree of ``serve``: the main process; with ``--processes K``, K designer processes (spawned,
``app.gui.processes``); each designer has a prediction pool (``app.gui.predictor``): multiprocessing's
forkserver, which ends by itself when its owner's end of a pipe closes, and the pool workers, children of
the forkserver, which die with it (PDEATHSIG) and watch their owner.
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

import psutil  # type: ignore[import-untyped]

PR_SET_PDEATHSIG = 1        # <linux/prctl.h>
WATCH_EVERY = 0.25          # s between two looks at the owner


def die_with_parent(sig: int = signal.SIGKILL) -> bool:
    """Ask the kernel to send sig to this process when its parent thread ends (Linux); whether it was set."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def started_at(pid: int) -> float | None:
    """The start time of process pid (psutil's create_time, s since the epoch); None: no such process."""
    try:
        return float(psutil.Process(pid).create_time())
    except psutil.Error:
        return None


def alive(pid: int, started: float | None) -> bool:
    """Whether process pid still runs (not a zombie) and is the one that started at ``started``."""
    try:
        p = psutil.Process(pid)
        if started is not None and abs(p.create_time() - started) > 0.01:
            return False                 # the number was reused by another process
        return p.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def watch_owner(owner: int, started: float | None, every: float = WATCH_EVERY) -> threading.Thread:
    """Start a daemon thread that ends this process at once (``os._exit(0)``) when process owner (started at
    ``started``, see started_at) is gone."""
    def run() -> None:
        while alive(owner, started):
            time.sleep(every)
        os._exit(0)
    t = threading.Thread(target=run, daemon=True, name="owner-watch")
    t.start()
    return t
