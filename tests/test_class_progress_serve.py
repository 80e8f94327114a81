"""A class on `serve --processes 2 --class-db FILE` (issue 26 item 4), driven by protocol clients that keep a
page's localStorage (app.classroom.page_client): two students reach different steps of a lesson, the
lecturer's Class view (its secret-token address, as printed) counts them per step, nothing of the view
reaches a student's page, and after a server restart on the same port the students' Lesson tabs resume at
their steps and the view shows the same counts. Behaviour only, generous waits (the machine is loaded)."""
from __future__ import annotations

import asyncio
import json
import re
import sqlite3
from pathlib import Path

import pytest

from app.classroom import load as cr
from app.classroom import page_client as pc
from app.gui.student import KEY_ID, KEY_NAME

pytestmark = [pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
WAIT = 240.0
LESSON = "schemes"
TITLE = json.loads((ROOT / "lessons" / f"{LESSON}.json").read_text())["title"]
STEP = re.compile(r"#### Step (\d+) of (\d+)")
VIEW_WORDS = ("Class progress", "students on it", "Holds most students back", "Download the table")


def step_on(s: pc.Student) -> int | None:
    """The step number the Lesson tab shows (1-based; None: none shown)."""
    for text in s.markdown.values():
        m = STEP.search(text)
        if m:
            return int(m.group(1))
    return None


def view_text(v: pc.Student) -> str:
    return "\n".join(v.markdown.values())


def counts_in(text: str) -> dict[str, int]:
    """The Class view's rows for the lesson: step ('1', '2', ..., 'finished') -> students on it."""
    part = text.split(f"#### {TITLE}", 1)[1] if f"#### {TITLE}" in text else ""
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^\| (\d+|finished) \| (\d+) \|", part, re.M)}


async def start_lesson(s: pc.Student) -> None:
    await s.wait_for(lambda: KEY_ID in s.storage, WAIT, "the student's id kept in the page")
    await s.set_value("GuiDropdownMessage", "Lesson", TITLE)
    await s.set_value("GuiButtonMessage", "Start lesson", True)
    await s.wait_for(lambda: step_on(s) == 1, WAIT, "step 1 of the lesson")


async def open_view(url: str) -> pc.Student:
    v = pc.Student(url, 99)
    await v.connect(WAIT, panel=False)
    await v.wait_for(lambda: "Class progress" in view_text(v), WAIT, "the Class view")
    return v


def test_two_students_on_two_processes_the_class_view_counts_them_and_a_restart_keeps_it(tmp_path):
    db = tmp_path / "class.sqlite"
    srv = cr.Server(str(ROOT / "presets" / "paper-section-vi.json"), processes=2, timeout=WAIT, class_db=str(db))
    port = int(srv.url.rsplit(":", 1)[1].strip("/"))
    storages: list[dict[str, str]] = []
    try:
        assert srv.class_ws is not None and "/class-" in srv.class_ws
        token = srv.class_ws.rsplit("/class-", 1)[1]

        async def first_visit():
            a, b = pc.Student(srv.ws_url, 0), pc.Student(srv.ws_url, 1)
            try:
                for s in (a, b):
                    await s.connect(WAIT)
                await a.set_value("GuiTextMessage", "Your name", "Ada")
                await start_lesson(a)
                await start_lesson(b)
                # a passes step 1 (switch to exchange, the run converges): on step 2; b stays on step 1
                await a.set_value("GuiDropdownMessage", pc.SCHEME_LABEL, "exchange")
                await a.wait_for(lambda: step_on(a) == 2, WAIT, "step 2 after exchange converged")
                assert step_on(b) == 1
                v = await open_view(srv.class_ws)
                try:
                    await v.wait_for(lambda: counts_in(view_text(v)) == {"1": 1, "2": 1, "3": 0, "finished": 0},
                                     WAIT, "the counts 1 on step 1, 1 on step 2")
                    assert "step 1 of" in view_text(v)        # a tie: the earlier step holds most back
                finally:
                    await v.close()
                # nothing of the view in either student's page: its words, its token
                for s in (a, b):
                    seen = "\n".join(s.markdown.values()) + json.dumps([h.get("props") for h in s.handles.values()],
                                                                       default=str)
                    assert not [w for w in (*VIEW_WORDS, token) if w in seen]
                storages.extend([a.storage, b.storage])
            finally:
                for s in (a, b):
                    await s.close()
        asyncio.run(first_visit())
        assert storages[0][KEY_ID] != storages[1][KEY_ID] and storages[0][KEY_NAME] == "Ada"
    finally:
        assert srv.stop(timeout=60) == 0, srv.lines[-20:]

    con = sqlite3.connect(db)           # what the server wrote, as any program reads the file
    try:
        rows = sorted(con.execute("SELECT student, name, lesson, step, steps FROM progress").fetchall(),
                      key=lambda r: r[3])
    finally:
        con.close()
    assert rows == [(storages[1][KEY_ID], "", LESSON, 0, 3), (storages[0][KEY_ID], "Ada", LESSON, 1, 3)]

    srv = cr.Server(str(ROOT / "presets" / "paper-section-vi.json"), processes=2, timeout=WAIT, class_db=str(db),
                    port=port)
    try:
        assert srv.url.endswith(f":{port}") and srv.class_ws is not None
        assert srv.class_ws.rsplit("/class-", 1)[1] != token          # a new secret each start

        async def second_visit():
            a, b = (pc.Student(srv.ws_url, i, storage=dict(st)) for i, st in enumerate(storages))
            try:
                for s in (a, b):
                    await s.connect(WAIT)
                await a.wait_for(lambda: step_on(a) == 2, WAIT, "student a's lesson resumed at step 2")
                await b.wait_for(lambda: step_on(b) == 1, WAIT, "student b's lesson resumed at step 1")
                name = a.handle("GuiTextMessage", "Your name")
                await a.wait_for(lambda: name.get("value") == "Ada" or name["props"].get("value") == "Ada", WAIT,
                                 "the name kept in the page shown again")
                v = await open_view(srv.class_ws)
                try:
                    await v.wait_for(lambda: counts_in(view_text(v)) == {"1": 1, "2": 1, "3": 0, "finished": 0},
                                     WAIT, "the same counts after the restart")
                finally:
                    await v.close()
            finally:
                for s in (a, b):
                    await s.close()
        asyncio.run(second_visit())
    finally:
        assert srv.stop(timeout=60) == 0, srv.lines[-20:]
