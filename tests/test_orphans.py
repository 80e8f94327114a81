"""No orphans (issue 25): `formation-designer serve` (one process, --processes 2, --lecture) and everything it
started end within 2 s of SIGTERM or Ctrl-C, and within 2 s of its main process dying by SIGKILL, which
runs no cleanup at all (app.gui.orphans).

Every process of the server's tree is found by an environment variable set on the command (inherited by
spawned, forked and forkserver children), so that a process adopted by init once its parent died is found
as well as a child.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import psutil
import pytest
from proc_util import describe, kill_all, marked, wait_gone

ROOT = Path(__file__).resolve().parents[1]
MARK = "FORMATION_DESIGNER_ORPHAN_TEST"
START_S = 240.0           # a loaded machine: imports, the kernels loaded in every worker
WITHIN_S = 2.0            # the bound, from the signal to the last process gone

pytestmark = pytest.mark.slow

# (the serve options, the processes of a complete tree at least: main, designers, forkservers, workers)
SHAPES = {"one": ([], 1 + 3), "two": (["--processes", "2"], 1 + 2 * 4), "lecture": (["--lecture"], 1 + 3)}


def _serve(shape: str):
    """The server of that shape in its own session (a process group: Ctrl-C in its terminal), once every
    process it starts at launch is up; (Popen, mark, pids of the tree)."""
    token = uuid.uuid4().hex
    args, least = SHAPES[shape]
    if shape != "lecture":
        args = args or ["--processes", "1"]
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", "0", *args],
                            cwd=ROOT, env={**os.environ, MARK: token, "PYTHONUNBUFFERED": "1"},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    lines: list[str] = []
    up = threading.Event()

    def drain():
        assert proc.stdout is not None
        for ln in proc.stdout:
            lines.append(ln.rstrip())
            if re.search(r"open http://\S+ in a browser|students open:", ln):
                up.set()
        up.set()
    threading.Thread(target=drain, daemon=True).start()
    try:
        assert up.wait(START_S) and proc.poll() is None, "\n".join(lines[-20:])
        # the pools start their workers at launch (the kernels' warm-up): wait until the tree is whole and still
        end, last, since = time.monotonic() + START_S, -1, time.monotonic()
        while time.monotonic() < end:
            n = len(marked(MARK, token))
            if n != last:
                last, since = n, time.monotonic()
            elif n >= least and time.monotonic() - since > 2.0:
                break
            time.sleep(0.2)
        tree = marked(MARK, token)
        assert len(tree) >= least, describe(tree)
    except BaseException:
        kill_all(marked(MARK, token))
        raise
    return proc, token, tree


def _alive(p: psutil.Process) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def _ends_within(proc, token, tree, send) -> None:
    try:
        t0 = time.monotonic()
        send()
        left = wait_gone(MARK, token, WITHIN_S)
        while [p for p in tree if _alive(p)] and time.monotonic() - t0 < WITHIN_S:    # a process ending has
            time.sleep(0.02)                                                         # no environment to read
        left += [p for p in tree if _alive(p) and p not in left]
        took = time.monotonic() - t0
        print(f"[orphans] {len(tree)} processes, all gone {took:.2f} s after the signal", file=sys.__stdout__)
        assert not left, f"still running {took:.1f} s after the signal: {describe(left)}"
        proc.wait(10)
    finally:
        kill_all(marked(MARK, token))
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


@pytest.mark.parametrize("shape", ["one", "two", "lecture"])
def test_a_killed_server_leaves_no_process(shape):
    # guards: PDEATHSIG of the designer processes and pool workers, the workers' owner watch, the forkserver's
    # own end (its pipe from the owner closes): nothing of the tree survives its main process's SIGKILL
    proc, token, tree = _serve(shape)
    _ends_within(proc, token, tree, lambda: os.kill(proc.pid, signal.SIGKILL))
    assert proc.returncode == -signal.SIGKILL


@pytest.mark.parametrize("shape,how", [("one", "term"), ("two", "term"), ("two", "ctrl-c"), ("lecture", "ctrl-c")])
def test_sigterm_or_ctrl_c_stops_the_server_and_everything_it_started(shape, how):
    # guards: serve's SIGTERM handler (Ctrl-C's path), Processes.stop's bound, PredictionPool.close stopping its
    # workers at once; Ctrl-C in a terminal reaches the whole process group
    proc, token, tree = _serve(shape)
    send = (lambda: os.kill(proc.pid, signal.SIGTERM)) if how == "term" else \
        (lambda: os.killpg(proc.pid, signal.SIGINT))
    _ends_within(proc, token, tree, send)
    assert proc.returncode in (0, 130), proc.returncode    # a clean stop (130: interrupted)
