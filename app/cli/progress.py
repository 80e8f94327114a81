"""The progress bar of run and sweep on stderr (only on a terminal), shared by both commands."""
from __future__ import annotations

import os
import sys


def progress_bar(total: int, label: str, unit: str = "step"):
    """(tqdm bar, callback(k, steps) that moves it to k of total) on stderr, drawn only on a terminal."""
    from tqdm import tqdm
    tty = sys.stderr.isatty()
    try:
        size = os.get_terminal_size(sys.stderr.fileno()) if tty else None
    except (OSError, ValueError):
        size = None
    known = size is not None and size.columns > 0 and size.lines > 0
    # A terminal that reports no size (some ptys, CI) would get no bar at all: assume 80 x 24 there.
    bar = tqdm(total=total, desc=label, unit=unit, file=sys.stderr, dynamic_ncols=known,
               ncols=None if known else 80, nrows=None if known else 24, disable=not tty, leave=True,
               mininterval=0.2)

    def cb(k, steps):
        bar.update(k - bar.n)
    return bar, cb
