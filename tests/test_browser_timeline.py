"""The Timeline tab in real headless Chromium: a timeline preset's changes listed, one added at the current
time, a refused time, one deleted; a leader path template applied and its schedule row edited in the
table, and the saved preset is what the user got.

Driven with the mouse and keyboard; the server-side session and the downloaded JSON are the oracles.
"""
from __future__ import annotations

import json
import math

import pytest
from browser_util import clear_notifications, click_run, goto_tab, notification, row, wait_for
from test_browser_lecture import load, tab_text

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


def choose(page, label, option):
    row(page, label).locator("input").first.click()
    page.get_by_role("option", name=option, exact=True).click()


def type_number(page, label, value):
    box = row(page, label).locator("input").first
    box.fill(str(value))
    box.press("Tab")


def test_timeline_tab_lists_adds_refuses_and_deletes(tab):
    from app.gui import intents as it
    page, s = tab
    load(page, s, "wedge-to-line.json")
    goto_tab(page, "Timeline")
    wait_for(lambda: "30 s · new formation (4 slots)" in tab_text(page), 20, what="the preset's change listed")
    # the leader's planned path and the change's mark are drawn in the scene
    assert s.views.timeline.path.visible and [lab.text for lab in s.views.timeline.labels] == ["30 s"]

    # five steps, then R2 fails here (t = 0.5 s)
    for _ in range(5):
        s.post(it.Step())
    wait_for(lambda: s.wait_idle() and s.sim_k == 5, 20, what="five steps")
    wait_for(lambda: "now t = 0.5 s" in tab_text(page), 20, what="the listing at t = 0.5 s")
    choose(page, "Robot to fail", "R2")
    page.get_by_role("button", name="Fail this robot here").click()
    wait_for(lambda: s.wait_idle() and len(s.preset.events) == 2, 20, what="the new event")
    assert (s.preset.events[1].t, s.preset.events[1].fail) == (0.5, 2)
    wait_for(lambda: "0.5 s · R2 fails" in tab_text(page), 20, what="the new change listed")
    assert row(page, "Change").locator("input").first.input_value().startswith("1 · t = 0.5 s · R2 fails")
    # the run took it at once: R2 stands still from 0.5 s on
    click_run(page, "Step")
    wait_for(lambda: s.wait_idle() and s.sim_k == 6, 20, what="one more step")
    assert s.sim.history("v")[-1][1] == 0.0 and s.sim.history("omega")[-1][1] == 0.0

    # a time after the end is refused, naming the field; the design stays
    before = s.preset_json()
    clear_notifications(page)
    type_number(page, "At t (s)", 99)
    notification(page, "Refused: Timeline entry").first.wait_for(timeout=20000)
    assert "events.1.t: 99 s is at or after the end of the run (60 s)" in notification(
        page, "Refused: Timeline entry").first.inner_text()
    assert s.wait_idle() and s.preset_json() == before
    wait_for(lambda: row(page, "At t (s)").locator("input").first.input_value() == "0.5", 20,
             what="the box back at 0.5")

    # delete the formation switch
    choose(page, "Change", "2 · t = 30 s · new formation (4 slots)")
    wait_for(lambda: s.wait_idle() and s.view.event == 1, 20, what="the formation switch chosen")
    page.get_by_role("button", name="Delete this change").click()
    wait_for(lambda: s.wait_idle() and len(s.preset.events) == 1, 20, what="the switch deleted")
    wait_for(lambda: "new formation" not in tab_text(page), 20, what="the switch gone from the listing")
    assert not s.errors, s.errors
    goto_tab(page, "Design")


def test_leader_path_template_and_schedule_rows_are_what_is_saved(tab, tmp_path):
    page, s = tab
    load(page, s, "wedge-to-line.json")
    goto_tab(page, "Timeline")
    # a figure-8 for the leader, turning at 0.25 rad/s
    choose(page, "Path", "Figure-8")
    type_number(page, "Path turn rate |ω| (rad/s)", 0.25)
    wait_for(lambda: float(s.views.panels.timeline.path_turn.value) == 0.25, 20, what="0.25 rad/s typed")
    page.get_by_role("button", name="Apply to the leader").click()
    flip = round(round(2 * math.pi / 0.25 / 0.1) * 0.1, 9)
    wait_for(lambda: s.wait_idle() and s.preset.leader.schedule is not None, 20, what="the schedule")
    assert [(e.t, e.v, e.omega) for e in s.preset.leader.schedule] == [(flip, 0.4, -0.25)]
    boxes = row(page, "Row 1").locator("input")
    wait_for(lambda: [boxes.nth(k).input_value() for k in range(3)] == [f"{flip:g}", "0.4", "-0.25"], 20,
             what="the schedule's row in the table")
    # the table: row 1 moved to 40 s at 0.3 m/s, straight on
    boxes.nth(0).fill("40")
    boxes.nth(1).fill("0.3")
    boxes.nth(2).fill("0")
    boxes.nth(2).press("Tab")
    wait_for(lambda: s.wait_idle() and [(e.t, e.v, e.omega) for e in s.preset.leader.schedule] == [(40.0, 0.3, 0.0)],
             20, what="the edited row")
    wait_for(lambda: "40 s · the leader drives v = 0.3 m/s, ω = 0 rad/s" in tab_text(page), 20,
             what="the edited row listed")

    # what the user saves: the formation switch kept, the leader's new path
    goto_tab(page, "Presets")
    with page.expect_download(timeout=30000) as dl:
        page.get_by_role("button", name="Save JSON").click()
    path = tmp_path / "saved.json"
    dl.value.save_as(path)
    saved = json.loads(path.read_text())
    assert saved["events"] == json.loads(s.preset_json())["events"] and saved["events"][0]["t"] == 30.0
    assert saved["leader"]["omega"] == 0.25 and saved["leader"]["schedule"] == [{"t": 40.0, "v": 0.3,
                                                                                  "omega": 0.0}]
    assert not s.errors, s.errors
    goto_tab(page, "Design")
