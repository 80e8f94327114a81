"""`formation-designer bench --redraw N[,N...]`: the drag -> redraw figure (issue 25), server-side.

A designer runs in a process of its own; N browserless students (app.page_client) connect, play the paper
preset to t = warm_t s (histories full), then every drag_every-th one drags a slot back and forth while the
run plays (at the page's rate: an update every 50 ms). Each session records, for every drag message that
asks for a prediction (app.gui.designing: the drag's end, and a move PRED_DRAG_INTERVAL s after the last
request), the time from the message received to the first prediction update handed to viser after it
(``Session.redraws``). Printed beside the issue's targets with the server's cores and the kB/s received
per session.
"""
from __future__ import annotations

import asyncio
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from typing import Any

REDRAW_TARGETS = {1: 0.05, 15: 0.1}      # s: drag -> redraw p95 on one session, and with 15 (issue 25)
CORES_TARGET, KBS_TARGET = 0.03, 150.0   # per active session


async def _drags(s: Any, until: float) -> None:
    """Drag the student's first slot to and fro (0.3 m, 15 moves of 50 ms, then 0.25 s still) until until."""
    slot = sorted(s.gizmos)[0]
    k = 0
    while time.perf_counter() < until:
        x, y = s.gizmos[slot][1][:2]
        sign = 1 if k % 2 == 0 else -1
        await s.drag(slot, [(x + sign * 0.3 * j / 15, y + 0.1 * math.sin(math.pi * j / 15)) for j in range(1, 16)])
        await asyncio.sleep(0.25)
        k += 1


async def _classroom(url: str, n: int, seconds: float, warm_t: float, pid: int, drag_every: int,
                     timeout: float, collect: Any) -> dict[str, Any]:
    """The students' part; collect() returns the sessions' redraws (s), called while they are still open."""
    from app.classroom.load import _cpu_seconds, warm_up
    from app.classroom.page_client import Student
    students = [Student(url, i) for i in range(n)]
    for s in students:
        await s.connect(timeout)
    await asyncio.gather(*(warm_up(s, warm_t, max(timeout, 30 * warm_t)) for s in students))
    draggers = [s for i, s in enumerate(students) if n == 1 or i % drag_every == drag_every - 1]
    b0 = [s.bytes_in for s in draggers]
    cpu0, w0 = _cpu_seconds([pid]), time.perf_counter()
    await asyncio.gather(*(_drags(s, w0 + seconds) for s in draggers))
    wall = time.perf_counter() - w0
    cpu = (_cpu_seconds([pid]) - cpu0) / wall
    kbs = [(s.bytes_in - b) / wall / 1e3 for s, b in zip(draggers, b0, strict=True)]
    lat = collect()
    for s in students:
        try:
            await s.close()
        except Exception:          # the designer stopped first
            pass
    return {"lat": lat, "sessions": n, "dragging": len(draggers), "seconds": round(wall, 1), "server_cores": cpu,
            "cores_per_session": cpu / n, "kB_s_per_dragging_session": sum(kbs) / len(kbs)}


def measure(n: int, seconds: float = 30.0, warm_t: float = 150.0, drag_every: int = 4,
            timeout: float = 180.0) -> dict[str, Any]:
    """One classroom of n sessions (see the module docstring): p50 / p95 drag -> redraw (s), cores, kB/s."""
    from app.classroom.load import classroom_preset, percentile
    with tempfile.TemporaryDirectory() as tmp:
        preset = classroom_preset(warm_t + 3 * seconds + 120.0, tmp)
        proc = subprocess.Popen([sys.executable, "-m", "app.gui.redraw_probe", preset], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True, bufsize=1)
        assert proc.stdin is not None and proc.stdout is not None
        try:
            line = proc.stdout.readline()
            while line and not line.startswith("port "):
                line = proc.stdout.readline()
            if not line:
                raise RuntimeError("the designer did not start")
            port = int(line.split()[1])
            load0 = os.getloadavg()[0]

            def collect() -> list[float]:
                assert proc.stdin is not None and proc.stdout is not None
                proc.stdin.write("report\n")
                out = proc.stdout.readline()
                while out and not out.startswith("["):
                    out = proc.stdout.readline()
                return json.loads(out) if out else []
            row = asyncio.run(_classroom(f"ws://127.0.0.1:{port}", n, seconds, warm_t, proc.pid, drag_every, timeout,
                                         collect))
            lat = row.pop("lat")
        finally:
            try:
                proc.stdin.write("stop\n")
                proc.stdin.close()
                proc.wait(30)
            except Exception:
                proc.kill()
    return {**row, "redraws": len(lat), "redraw_p50_s": percentile(lat, 50), "redraw_p95_s": percentile(lat, 95),
            "redraw_target_s": REDRAW_TARGETS.get(n), "load_1min": [load0, os.getloadavg()[0]]}


def _met(v: float | None, target: float | None) -> str:
    return "-" if v is None or target is None else ("yes" if v <= target else "NO")


def redraw_table(rows: list[dict[str, Any]]) -> str:
    """The figures beside their targets, one row per classroom."""
    from .tables import table
    body = [{**r, "met_redraw": _met(r["redraw_p95_s"], r["redraw_target_s"]),
             "met_cores": _met(r["cores_per_session"], CORES_TARGET),
             "met_kbs": _met(r["kB_s_per_dragging_session"], KBS_TARGET),
             "load": f"{r['load_1min'][0]:.1f} / {r['load_1min'][1]:.1f}"} for r in rows]
    cols = [("sessions", "sessions"), ("dragging", "dragging"), ("redraws", "redraws"),
            ("redraw_p50_s", "drag->redraw p50 [s]"), ("redraw_p95_s", "drag->redraw p95 [s]"), ("met_redraw", "met"),
            ("cores_per_session", "cores/session"), ("met_cores", "met"),
            ("kB_s_per_dragging_session", "kB/s per dragging session"), ("met_kbs", "met"),
            ("load", "load before/after")]
    body.append({**dict.fromkeys((k for k, _ in cols), ""), "sessions": "target",
                 "redraw_p95_s": "<= 0.05 (1), <= 0.1 (15)", "cores_per_session": f"<= {CORES_TARGET:g}",
                 "kB_s_per_dragging_session": f"<= {KBS_TARGET:g}"})
    return table(body, cols, "Drag -> redraw, server-side: from the drag message received to the first prediction "
                             f"update sent (paper preset, playing at 1x; {os.cpu_count()} cores)")


def redraw_main(sizes: list[int], seconds: float, warm_t: float, drag_every: int) -> int:
    """Measure each size in turn and print the table; returns 0."""
    rows = [measure(n, seconds, warm_t, drag_every) for n in sizes]
    print(redraw_table(rows), flush=True)
    return 0
