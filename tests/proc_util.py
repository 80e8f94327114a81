"""Finding the processes a test (or the test session) started, even those whose parent is gone.

Each is marked by an environment variable that every descendant inherits (spawned, forked, forkserver
children alike): ``marked(name, value)`` lists the live processes whose environment holds name=value, so
that an orphan adopted by init is found as well as a child.
"""
from __future__ import annotations

import os
import time

import psutil


def marked(name: str, value: str, exclude: tuple[int, ...] = ()) -> list[psutil.Process]:
    """The live (not zombie) processes whose initial environment has name=value, but those in exclude."""
    out = []
    for p in psutil.process_iter():
        if p.pid in exclude or p.pid == os.getpid():
            continue
        try:
            if p.environ().get(name) == value and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.Error:
            continue
    return out


def wait_gone(name: str, value: str, timeout: float, exclude: tuple[int, ...] = ()) -> list[psutil.Process]:
    """Wait up to timeout s for every process marked name=value to end; those still there (empty: all gone)."""
    end = time.monotonic() + timeout
    while True:
        left = marked(name, value, exclude)
        if not left or time.monotonic() >= end:
            return left
        time.sleep(0.05)


def describe(ps: list[psutil.Process]) -> list[str]:
    """pid, parent and command line of each process (for a failure message)."""
    out = []
    for p in ps:
        try:
            out.append(f"{p.pid} (parent {p.ppid()}): {' '.join(p.cmdline())[:160]}")
        except psutil.Error:
            out.append(f"{p.pid}: gone")
    return out


def kill_all(ps: list[psutil.Process]) -> None:
    """SIGKILL each (leftovers of a failed test must not outlive it)."""
    for p in ps:
        try:
            p.kill()
        except psutil.Error:
            pass
    psutil.wait_procs(ps, timeout=5)
