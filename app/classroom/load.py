"""A classroom without browsers: protocol clients (app.classroom.page_client.Student) that each drive their own
designer session.

``measure`` runs a classroom against a server that is already listening: every student plays (histories
are filled first by playing at the fastest speed up to ``warm_t`` simulated seconds, then the speed goes
back to 1x), then for ``seconds`` s each pauses and resumes, switches the coordination scheme (which
shows in the title and asks for a new predicted run) and some drag a slot gizmo. It reports, in s, the
click -> status, edit -> title, edit -> new prediction and drag end -> new prediction latencies, the
bytes and messages per second each client receives, the server's CPU (psutil, the server process and
its children) and each run's speed over the window (simulated over wall seconds while running, read
from the status line). ``bench`` starts the server in a subprocess for each classroom size.

No viser import here (app.gui alone knows viser): the wire format is read with msgspec and zstandard.
"""
from __future__ import annotations

import asyncio
import json
import logging
import math
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .page_client import SCHEME_LABEL, SPEED_LABEL, Status, Student

_log = logging.getLogger(__name__)

# The edit a student makes: the coordination scheme, live and shown in the title. The paper's case runs
# on under both (with 'hold' it diverges and the designer stops the run).
EDIT_SCHEMES = ("exchange", "drop")
WARM_SPEED = "8x"                        # the warm-up's speed: overshoots warm_t by 8x the status' lag
TRAILS_FULL_S = 150.0                    # app.gui.live.TRAIL_CAP periods of T = 0.1 s: trails are full

# The targets (issue 11, this 2-core machine, paper preset at 1x, histories full)
TARGETS = {"click_status_p95_s": 0.2, "edit_title_p95_s": 0.3, "edit_prediction_p95_s": 1.0,
           "kB_s_per_client": 150.0, "messages_s_per_client": 60.0, "cores_per_session": 0.03,
           "run_speed_min": 0.98}


# ------------------------------------------------------------------------------------------- the lesson

@dataclass
class Record:
    """What one classroom measured: latencies in s, per-client rates, the runs' speeds."""
    click: list[float] = field(default_factory=list)
    title: list[float] = field(default_factory=list)
    prediction: list[float] = field(default_factory=list)
    drag: list[float] = field(default_factory=list)
    timeouts: dict[str, int] = field(default_factory=dict)
    drags: int = 0

    def timeout(self, what: str) -> None:
        """Count a wait that ran out."""
        self.timeouts[what] = self.timeouts.get(what, 0) + 1


async def _timed(rec: Record, what: str, out: list[float], s: Student, act, pred, timeout: float) -> bool:
    t0 = time.perf_counter()
    await act()
    try:
        out.append(await s.wait_for(pred, timeout, what) - t0)
        return True
    except TimeoutError:
        rec.timeout(what)
        return False


async def warm_up(s: Student, warm_t: float, timeout: float) -> None:
    """Play at WARM_SPEED until the run's time reaches warm_t s (trails and plots full), then 1x. Not 'max': there
    the paper's run plays some 50 s a second, and the status (1 Hz while playing) could first show a time
    well past warm_t, or the end of a short run."""
    if warm_t > 0:
        await s.set_value("GuiDropdownMessage", SPEED_LABEL, WARM_SPEED)
    await s.click("Play")
    await s.wait_for(s.playing, timeout, "the run to start")
    await s.wait_for(lambda: s.status is not None and (s.status.t >= warm_t or s.status.state == "finished"),
                     timeout, f"the run at t = {warm_t:g} s")
    if s.status is not None and s.status.state == "finished":
        raise RuntimeError(f"student {s.index}: the run ended while warming up to t = {warm_t:g} s")
    await s.set_value("GuiDropdownMessage", SPEED_LABEL, "1x")
    await s.wait_for(lambda: "speed 1x" in s.status_text, timeout, "speed 1x")


async def lesson(s: Student, rec: Record, until: float, drags: bool, period: float, timeout: float,
                 rng: random.Random) -> None:
    """Until perf_counter() reaches until: pause and play, switch the scheme, (drags) drag a slot; a round
    every period s or so. Ends playing."""
    schemes = EDIT_SCHEMES
    slot = sorted(s.gizmos)[0] if s.gizmos else None
    await asyncio.sleep(rng.uniform(0, period))
    k = 0
    while time.perf_counter() < until:
        t_round = time.perf_counter()
        if await _timed(rec, "click -> paused", rec.click, s, lambda: s.click("Pause"),
                        lambda: s.status is not None and s.status.state == "paused", timeout):
            await asyncio.sleep(0.2)
        await _timed(rec, "click -> running", rec.click, s, lambda: s.click("Play"), s.playing, timeout)
        new = schemes[(k + 1) % 2]
        n0 = s.predictions
        t0 = time.perf_counter()
        await s.set_value("GuiDropdownMessage", SCHEME_LABEL, new)
        for what, out, pred in (("edit -> title", rec.title, lambda new=new: f"scheme *{new}*" in s.title),
                                ("edit -> prediction", rec.prediction, lambda n0=n0: s.predictions > n0)):
            try:
                out.append(await s.wait_for(pred, timeout, what) - t0)
            except TimeoutError:
                rec.timeout(what)
        if drags and slot is not None:
            x, y = s.gizmos[slot][1][:2]
            sign = 1 if k % 2 == 0 else -1
            path = [(x + sign * 0.3 * j / 15, y + sign * 0.15 * math.sin(math.pi * j / 15)) for j in range(1, 16)]
            n0 = s.predictions
            await s.drag(slot, path)
            t0 = time.perf_counter()
            rec.drags += 1
            try:
                rec.drag.append(await s.wait_for(lambda n0=n0: s.predictions > n0, timeout, "drag -> prediction") - t0)
            except TimeoutError:
                rec.timeout("drag -> prediction")
        k += 1
        await asyncio.sleep(max(0.0, period - (time.perf_counter() - t_round)) * rng.uniform(0.7, 1.3))


def run_speed(statuses: list[Status], t0: float, t1: float) -> float | None:
    """Simulated s per wall s while running, over status lines that arrived in [t0, t1] (pairs of
    consecutive 'running' lines; a pause and the line after it are left out). None: too few lines."""
    sim = wall = 0.0
    prev = None
    for st in statuses:
        if not t0 <= st.at <= t1:
            continue
        if prev is not None and prev.state.startswith("running") and st.state.startswith("running") \
                and st.t >= prev.t:
            sim += st.t - prev.t
            wall += st.at - prev.at
        prev = st
    return sim / wall if wall > 1.0 else None


def percentile(xs: list[float], q: float) -> float | None:
    """The q-th percentile (linear interpolation) of xs, None when empty."""
    if not xs:
        return None
    ys = sorted(xs)
    pos = (len(ys) - 1) * q / 100
    lo = math.floor(pos)
    hi = min(lo + 1, len(ys) - 1)
    return ys[lo] + (ys[hi] - ys[lo]) * (pos - lo)


def _cpu_seconds(pids: list[int]) -> float:
    """User + system CPU s of the processes pids and all their children."""
    import psutil  # type: ignore[import-untyped]
    total = 0.0
    seen: set[int] = set()
    for pid in pids:
        try:
            procs = [psutil.Process(pid)]
            procs += procs[0].children(recursive=True)
        except psutil.NoSuchProcess:
            continue
        for p in procs:
            if p.pid in seen:
                continue
            seen.add(p.pid)
            try:
                c = p.cpu_times()
                total += c.user + c.system
            except psutil.NoSuchProcess:
                pass
    return total


async def measure(url: str, n: int, seconds: float, server_pids: list[int] | None = None,
                  warm_t: float = TRAILS_FULL_S, drag_every: int = 4, period: float = 3.0,
                  timeout: float = 120.0, seed: int = 0, log=None) -> dict[str, Any]:
    """A classroom of n students on the server at url (ws://host:port): connect, warm up, then measure
    for seconds s. Every drag_every-th student also drags. Returns the figures (s, kB/s, messages/s,
    cores; see the module docstring)."""
    log = log or _log.info
    students = [Student(url, i) for i in range(n)]
    t_open = time.perf_counter()
    for s in students:            # one after another, as students come into the room
        await s.connect(timeout)
    log(f"{n} sessions open in {time.perf_counter() - t_open:.1f} s; warming up to t = {warm_t:g} s")
    t_warm = time.perf_counter()
    await asyncio.gather(*(warm_up(s, warm_t, max(timeout, 30 * warm_t)) for s in students))
    log(f"histories filled in {time.perf_counter() - t_warm:.1f} s; measuring {seconds:g} s")
    rec = Record()
    rngs = [random.Random(seed * 1000 + i) for i in range(n)]
    b0 = [(s.bytes_in, s.messages_in) for s in students]
    load = [os.getloadavg()[0]]        # other programs on the cores change every figure
    cpu0, w0 = _cpu_seconds(server_pids or []), time.perf_counter()
    until = w0 + seconds
    await asyncio.gather(*(lesson(s, rec, until, drag_every > 0 and i % drag_every == drag_every - 1, period,
                                  timeout, rngs[i]) for i, s in enumerate(students)))
    w1 = time.perf_counter()
    cpu1 = _cpu_seconds(server_pids or [])
    load.append(os.getloadavg()[0])
    wall = w1 - w0
    speeds = [run_speed(s.statuses, w0, w1) for s in students]
    kbs = [(s.bytes_in - b[0]) / wall / 1e3 for s, b in zip(students, b0, strict=True)]
    mps = [(s.messages_in - b[1]) / wall for s, b in zip(students, b0, strict=True)]
    for s in students:
        await s.close()
    cores = (cpu1 - cpu0) / wall if server_pids else None
    ok_speeds = [x for x in speeds if x is not None]
    return {
        "sessions": n, "seconds": round(wall, 1), "warm_t": warm_t, "drags": rec.drags,
        "click_status_p50_s": percentile(rec.click, 50), "click_status_p95_s": percentile(rec.click, 95),
        "edit_title_p50_s": percentile(rec.title, 50), "edit_title_p95_s": percentile(rec.title, 95),
        "edit_prediction_p50_s": percentile(rec.prediction, 50),
        "edit_prediction_p95_s": percentile(rec.prediction, 95),
        "drag_prediction_p50_s": percentile(rec.drag, 50), "drag_prediction_p95_s": percentile(rec.drag, 95),
        "kB_s_per_client": round(sum(kbs) / n), "kB_s_per_client_max": round(max(kbs)),
        "messages_s_per_client": round(sum(mps) / n), "messages_s_per_client_max": round(max(mps)),
        "server_cores": cores, "cores_per_session": None if cores is None else cores / n,
        "run_speed_min": min(ok_speeds) if ok_speeds else None,
        "run_speed_p50": percentile(ok_speeds, 50),
        "samples": {"click": len(rec.click), "title": len(rec.title), "prediction": len(rec.prediction),
                    "drag": len(rec.drag)},
        "timeouts": dict(rec.timeouts), "load_1min": load,
    }


# ------------------------------------------------------------------------------------------- the server

class Server:
    """`formation-designer serve PRESET --port 0 --processes K` in a subprocess; url once it listens."""

    def __init__(self, preset: str, processes: int = 1, timeout: float = 180.0, lecture: bool = False,
                 class_db: str | None = None, port: int = 0):
        """lecture: `serve --lecture` (one process); then ``lecturer_ws`` is the lecturer's websocket;
        class_db: `--class-db` (then ``class_ws`` is the Class view's websocket, once printed)."""
        cmd = [sys.executable, "-m", "app.cli", "serve", preset, "--port", str(port),
               *(["--lecture"] if lecture else ["--processes", str(processes)]),
               *(["--class-db", class_db] if class_db is not None else [])]
        self.lecturer_ws: str | None = None
        self.class_ws: str | None = None
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                                     cwd=Path(__file__).resolve().parents[1])
        self.lines: list[str] = []
        got = threading.Event()
        self.url: str | None = None

        def drain() -> None:
            assert self.proc.stdout is not None
            for ln in self.proc.stdout:
                self.lines.append(ln.rstrip())
                m = re.search(r"open (http://\S+?)/? in a browser", ln) or re.search(
                    r"students open:\s+(http://\S+?)/?$", ln)
                if m and self.url is None:
                    self.url = m.group(1)
                c = re.search(r"\?websocket=(ws://\S+/class-\S+)", ln)
                if c:
                    self.class_ws = c.group(1)
                w = re.search(r"\?websocket=(ws://\S+/lecture-\S+)", ln)
                if w:
                    self.lecturer_ws = w.group(1)
                if self.url is not None and (self.lecturer_ws or not lecture) and (self.class_ws or class_db is None):
                    got.set()
            got.set()
        threading.Thread(target=drain, daemon=True).start()
        if not got.wait(timeout) or self.url is None:
            self.stop()
            raise RuntimeError("the server did not start:\n" + "\n".join(self.lines[-30:]))

    @property
    def ws_url(self) -> str:
        """ws://host:port of the server."""
        assert self.url is not None
        return "ws://" + self.url.split("://", 1)[1].rstrip("/")

    def stop(self, timeout: float = 30.0) -> int:
        """Ctrl-C (SIGINT) to the server, then wait; kill it if it does not stop. Its exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        return self.proc.returncode


async def watch(url: str, lecturer_ws: str, n: int, seconds: float, server_pids: list[int] | None = None,
                warm_t: float = TRAILS_FULL_S, timeout: float = 120.0, log=None) -> dict[str, Any]:
    """A lecture (serve --lecture) watched by n viewers: the lecturer's tab plays the run (warmed up to warm_t
    s first), the viewers only watch; measured for seconds s. Returns the server's CPU, what a viewer
    receives and how far behind the lecturer's status a viewer's is."""
    log = log or _log.info
    lecturer = Student(lecturer_ws, 0)
    await lecturer.connect(timeout)
    viewers = [Student(url, i + 1) for i in range(n)]
    for v in viewers:
        await v.connect(timeout)
    log(f"the lecturer and {n} viewers open; warming up to t = {warm_t:g} s")
    await warm_up(lecturer, warm_t, max(timeout, 30 * warm_t))
    b0 = [(v.bytes_in, v.messages_in) for v in viewers]
    load = [os.getloadavg()[0]]
    cpu0, w0 = _cpu_seconds(server_pids or []), time.perf_counter()
    lags: list[float] = []
    while time.perf_counter() < w0 + seconds:
        await asyncio.sleep(1.0)
        if lecturer.status is not None:
            lags += [lecturer.status.t - v.status.t for v in viewers if v.status is not None]
    w1 = time.perf_counter()
    cpu1 = _cpu_seconds(server_pids or [])
    load.append(os.getloadavg()[0])
    wall = w1 - w0
    kbs = [(v.bytes_in - b[0]) / wall / 1e3 for v, b in zip(viewers, b0, strict=True)]
    mps = [(v.messages_in - b[1]) / wall for v, b in zip(viewers, b0, strict=True)]
    for s in [lecturer, *viewers]:
        await s.close()
    return {"viewers": n, "seconds": round(wall, 1), "warm_t": warm_t,
            "server_cores": None if not server_pids else (cpu1 - cpu0) / wall,
            "kB_s_per_viewer": round(sum(kbs) / n, 1) if n else None,
            "messages_s_per_viewer": round(sum(mps) / n, 1) if n else None,
            "viewer_lag_p95_s": percentile(lags, 95), "run_speed": run_speed(lecturer.statuses, w0, w1),
            "load_1min": load}


def lecture_bench(sizes: list[int], seconds: float = 60.0, warm_t: float = TRAILS_FULL_S,
                  log=None, preset: str | None = None) -> list[dict[str, Any]]:
    """For each n in sizes: a fresh `serve --lecture` of the paper's design (or the preset file preset), the
    lecturer playing and n viewers (``watch``)."""
    rows = []
    duration = float(warm_t + seconds + 45.0)
    source = preset
    with tempfile.TemporaryDirectory() as tmp:
        preset = classroom_preset(duration, tmp, source)
        for n in sizes:
            srv = Server(preset, lecture=True)
            try:
                assert srv.lecturer_ws is not None
                rows.append({"duration": duration, **asyncio.run(watch(srv.ws_url, srv.lecturer_ws, n, seconds,
                                                                       [srv.proc.pid], warm_t, log=log))})
            finally:
                srv.stop()
    return rows


def classroom_preset(duration: float, folder: str, source: str | None = None) -> str:
    """The paper's preset (or the preset file source) with a run of duration s (long enough that no run ends
    while measured)."""
    from app.paths import default_preset
    p = json.loads(Path(source or default_preset()).read_text())
    p["duration"] = float(duration)
    path = Path(folder) / "classroom.json"
    path.write_text(json.dumps(p))
    return str(path)


def bench(sizes: list[int], processes: list[int] | int = 1, seconds: float = 60.0, warm_t: float = TRAILS_FULL_S,
          drag_every: int = 4, duration: float | None = None, log=None, preset: str | None = None
          ) -> list[dict[str, Any]]:
    """For each K in processes and n in sizes: a fresh server with K processes, n students, the figures
    of ``measure``. Every student plays the paper's design (or the preset file preset). The runs last
    duration s (default: warm_t + seconds + 45 s, so that none ends while measured; every predicted run
    re-simulates the whole duration)."""
    rows = []
    duration = float(duration or warm_t + seconds + 45.0)
    source = preset
    with tempfile.TemporaryDirectory() as tmp:
        preset = classroom_preset(duration, tmp, source)
        design = Path(source).name if source else "paper preset"
        followers = len(json.loads(Path(preset).read_text())["followers"])
        for k in [processes] if isinstance(processes, int) else processes:
            for n in sizes:
                srv = Server(preset, k)
                try:
                    row = asyncio.run(measure(srv.ws_url, n, seconds, [srv.proc.pid], warm_t, drag_every, log=log))
                finally:
                    srv.stop()
                rows.append({"processes": k, "duration": duration, "design": design, "followers": followers, **row})
    return rows
