"""`bench --classroom` and `bench --classroom N --lecture`: a classroom of browserless sessions on one
server (app.classroom.load), one table with the issue's targets beside the figures."""
from __future__ import annotations

import json
import logging
import os
from typing import Any

from app.arg_types import number, whole_list

from .tables import table

SESSIONS = whole_list("session counts", 1, 200)
PROCESSES = whole_list("process counts", 1, 64)


SECONDS = number("a number of seconds", 0.0, 1e5)


# (key, measure, column heading); the target, where it sets one, is app.classroom.load.TARGETS[key]
CLASSROOM_COLUMNS = (
    ("click_status_p50_s", "click -> status p50 [s]", "click p50"),
    ("click_status_p95_s", "click -> status p95 [s]", "click p95"),
    ("edit_title_p50_s", "edit -> title p50 [s]", "title p50"),
    ("edit_title_p95_s", "edit -> title p95 [s]", "title p95"),
    ("edit_prediction_p50_s", "edit -> new prediction p50 [s]", "pred. p50"),
    ("edit_prediction_p95_s", "edit -> new prediction p95 [s]", "pred. p95"),
    ("drag_prediction_p95_s", "drag end -> new prediction p95 [s]", "drag pred. p95"),
    ("kB_s_per_client", "received per client [kB/s]", "kB/s"),
    ("messages_s_per_client", "messages per client [1/s]", "msg/s"),
    ("server_cores", "server CPU [cores]", "cores"),
    ("cores_per_session", "server CPU per session [cores]", "cores/session"),
    ("run_speed_min", "slowest run [x real time]", "slowest run"),
    ("run_speed_p50", "median run [x real time]", "median run"),
)


def _target(key: str) -> str | None:
    from app.classroom.load import TARGETS
    t = TARGETS.get(key)
    return None if t is None else (f">= {t:g}" if key == "run_speed_min" else f"<= {t:g}")


def _met(key: str, v: float | None) -> str:
    from app.classroom.load import TARGETS
    t = TARGETS.get(key)
    if t is None or v is None:
        return "-"
    return "yes" if (v >= t if key == "run_speed_min" else v <= t) else "NO"


def classroom_tables(rows: list[dict[str, Any]]) -> str:
    """The classroom figures: one row per measure (one classroom) or one row per size (several), with
    the issue's targets beside them."""
    r0 = rows[0]
    ks = sorted({r["processes"] for r in rows})
    design = r0.get("design", "paper preset")
    title = (f"Classroom: {design} ({r0.get('followers', 5)} followers, {r0['duration']:g} s runs) at 1x, "
             f"histories filled to t = {r0['warm_t']:g} s, "
             f"{'/'.join(map(str, ks))} server process(es), about {r0['seconds']:g} s measured; "
             f"{os.cpu_count()} cores")
    if len(rows) == 1:
        body = [{"measure": m, "value": r0[k], "target": _target(k), "met": _met(k, r0[k])}
                for k, m, _ in CLASSROOM_COLUMNS]
        out = table(body, [("measure", "measure"), ("value", "measured"), ("target", "target"), ("met", "met")],
                    title + f", {r0['sessions']} sessions")
    else:
        cols = [("processes", "processes"), ("sessions", "sessions"), *((k, h) for k, _, h in CLASSROOM_COLUMNS)]
        trow = {"processes": "target", "sessions": "", **{k: _target(k) for k, _, _ in CLASSROOM_COLUMNS}}
        out = table([*rows, trow], cols, title)
    extra = [f"  {r['processes']} process(es), {r['sessions']} sessions: samples {r['samples']}, {r['drags']} drags, "
             f"1-min load average {r['load_1min'][0]:.1f} before, {r['load_1min'][1]:.1f} after"
             + (f", waits that ran out: {r['timeouts']}" if r["timeouts"] else "") for r in rows]
    return out + "\n" + "\n".join(extra)


LECTURE_CORES = 0.5        # issue 11: a lecture watched by 50 uses less than half a core


def lecture_table(rows: list[dict[str, Any]]) -> str:
    """The lecture figures, one row per number of viewers."""
    cols = [("viewers", "viewers"), ("server_cores", "server CPU [cores]"), ("kB_s_per_viewer", "kB/s per viewer"),
            ("messages_s_per_viewer", "msg/s per viewer"), ("viewer_lag_p95_s", "viewer behind p95 [s]"),
            ("run_speed", "run [x real time]"), ("met", f"< {LECTURE_CORES:g} core")]
    body = [{**r, "met": "-" if r["server_cores"] is None else ("yes" if r["server_cores"] < LECTURE_CORES
                                                                  else "NO")} for r in rows]
    r0 = rows[0]
    return table(body, cols, f"Lecture (serve --lecture): the lecturer plays the paper preset ({r0['duration']:g} s "
                             f"run) at 1x, histories filled to t = {r0['warm_t']:g} s, viewers watch; about "
                             f"{r0['seconds']:g} s measured; {os.cpu_count()} cores")


def classroom_main(a) -> int:
    """`bench --classroom N[,N...] [--lecture]`: the classroom (app.classroom.load.bench) or lecture table;
    returns 0."""
    from app.classroom import load as classroom
    log = logging.getLogger(__name__).info
    if a.lecture:
        lrows = classroom.lecture_bench(a.classroom, seconds=a.seconds, warm_t=a.warm_up, log=log, preset=a.preset)
        print(lecture_table(lrows), flush=True)
        if a.json:
            from core.preset_io import atomic_write
            atomic_write(a.json, json.dumps({"lecture": lrows}, indent=2, default=float))
            print(f"\nwrote {a.json}")
        return 0
    rows = classroom.bench(a.classroom, processes=a.processes, seconds=a.seconds, warm_t=a.warm_up,
                           drag_every=a.drag_every, log=log, preset=a.preset)
    print(classroom_tables(rows), flush=True)
    if a.json:
        from core.preset_io import atomic_write
        atomic_write(a.json, json.dumps({"classroom": rows}, indent=2, default=float))
        print(f"\nwrote {a.json}")
    return 0
