"""`python -m app.gui.redraw_probe PRESET`: a designer for `bench --redraw` (app.bench.redraw), which knows
no viser. Prints its port; on 'report' on stdin prints every session's drag -> redraw times (s, JSON) once
no drag waits for its redraw (at most 120 s); on 'stop' (or the end of stdin) stops."""
from __future__ import annotations

import json
import sys
import time

from .launch import serve
from .server import Designer


def main(preset: str) -> int:
    d = serve(preset, port=0, block=False)
    assert isinstance(d, Designer)          # one process (processes=1)
    print(f"port {d.port}", flush=True)
    try:
        for line in sys.stdin:
            if line.strip() != "report":
                break
            end = time.monotonic() + 120.0      # the drags still waiting for their redraw are counted too
            while any(s._redraw_wait for s in list(d.sessions.values())) and time.monotonic() < end:
                time.sleep(0.05)
            print(json.dumps([x for s in list(d.sessions.values()) for x in s.redraws]), flush=True)
    finally:
        d.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
