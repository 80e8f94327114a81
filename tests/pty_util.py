"""Run the command line on a pseudo-terminal (its progress bars draw only on a terminal)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cli_on_a_terminal(*args: str, timeout: float = 120.0) -> tuple[int, str]:
    """`python -m app.cli ARGS` with a terminal as stdout and stderr, from the repository root; returns
    (exit status, everything it wrote)."""
    import pty
    import select
    pid, fd = pty.fork()
    if pid == 0:  # child
        os.chdir(ROOT)
        os.execvp(sys.executable, [sys.executable, "-m", "app.cli", *args])
    data = b""
    while True:
        r, _, _ = select.select([fd], [], [], timeout)
        if not r:
            break
        try:
            chunk = os.read(fd, 65536)
        except OSError:
            break
        if not chunk:
            break
        data += chunk
    _, status = os.waitpid(pid, 0)
    return os.WEXITSTATUS(status), data.decode("utf-8", "replace")
