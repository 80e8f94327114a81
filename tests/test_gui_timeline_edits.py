"""The Timeline tab's edits (no browser): the run's changes listed in time order, changes added at a time
from the design, edited and deleted, refusals naming the field, the leader's path templates checked
against closed-form circles, the plots' vertical lines; and the same edits through a session (undo, the
design unchanged on a refusal, the plots' change series)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_gui_safety import _session
from test_gui_session import _wait

import core
from app.gui import intents as it
from app.gui import timeline_edits as tl
from app.paths import presets_dir


def _p(name):
    return core.read_preset(presets_dir() / name)


@pytest.fixture(scope="module")
def wedge():
    return _p("wedge-to-line.json")


def _refused(fn, *needles):
    with pytest.raises(core.PresetError) as e:
        fn()
    text = "\n".join(e.value.errors)
    for n in needles:
        assert n in text, text
    return text


# ------------------------------------------------------------------------------------------ listing

def test_entries_in_time_order_schedule_first_same_time_in_preset_order(wedge):
    p = tl.fail_here(wedge, 40.0, 1)                      # events.1, later than events.0 at 30 s
    p = tl.drop_link_here(p, 10.0, None, 0)               # events.2, the earliest
    p = tl.drop_link_here(p, 10.0, 0, 2)                  # events.3, same time: after events.2
    p = tl.add_schedule_row(p, 10.0)                      # schedule.0 at the same time: first
    es = tl.entries(p)
    assert [(e.source, e.n) for e in es] == [("schedule", 0), ("events", 2), ("events", 3), ("events", 0),
                                            ("events", 1)]
    assert [e.t for e in es] == [10.0, 10.0, 10.0, 30.0, 40.0]
    assert [e.kind for e in es] == ["leader", "pin", "edge", "formation", "fail"]
    assert es[1].text == "the leader stops pinning R1 (b_1 = 0)"
    assert es[2].text == "R3 stops hearing R1 (a_31 = 0)"
    assert es[4].text.startswith("R2 fails")
    # the engine applies the same-time pin and edge in this order and the events as written
    tlin = core.Scenario.from_preset(p).timeline
    assert [c.kind for c in tlin.changes] == ["pin", "edge", "formation", "fail"]


# ------------------------------------------------------------------------------------------ adding

def test_added_events_are_on_the_grid_and_say_what_the_engine_does(wedge):
    p = tl.formation_here(wedge, 12.34)
    ev = p.events[-1]
    assert ev.t == pytest.approx(12.3, abs=1e-12)
    assert ev.formation == [tuple(f.offset) for f in wedge.followers]        # the design's current slots
    q = tl.formation_here(wedge, 5.0, "Line", 0.4)
    assert np.allclose(q.events[-1].formation, np.c_[np.zeros(4), -0.4 * np.arange(1, 5)])
    # the engine changes the pattern at step 123
    sc = core.Scenario.from_preset(p)
    assert 123 in sc.timeline.change_steps and not sc.timeline.notes
    r = tl.fail_here(wedge, 20.0, 3)
    assert r.events[-1].fail == 4
    assert core.timeline.at_step(core.Scenario.from_preset(r), 200).failed.tolist() == [False] * 3 + [True]
    d = tl.drop_link_here(wedge, 20.0, 0, 2)
    assert (d.events[-1].edge, d.events[-1].weight) == ([1, 3], 0.0)
    assert core.timeline.at_step(core.Scenario.from_preset(d), 200).A[2, 0] == 0.0
    assert core.timeline.at_step(core.Scenario.from_preset(d), 199).A[2, 0] == 1.0


@pytest.mark.parametrize("t, needle", [(-0.5, "events.1.t: -0.5 s is negative"),
                                       (60.0, "events.1.t: 60 s is at or after the end of the run (60 s)"),
                                       (75.0, "events.1.t: 75 s is at or after the end"),
                                       (math.nan, "events.1.t: nan is not a finite number")])
def test_a_time_outside_the_run_is_refused_naming_the_field(wedge, t, needle):
    before = wedge.to_json()
    _refused(lambda: tl.fail_here(wedge, t, 0), needle, "give a time from 0 to 59.9 s")
    assert wedge.to_json() == before


def test_a_robot_that_does_not_exist_is_refused(wedge):
    _refused(lambda: tl.fail_here(wedge, 5.0, 4), "events.fail: there is no R5 (followers are R1..R4)")
    _refused(lambda: tl.drop_link_here(wedge, 5.0, 7, 0), "events: sender: there is no R8")
    _refused(lambda: tl.edit_entry(tl.fail_here(wedge, 5.0, 0), "events", 1, robot=9), "events.1.fail")


def test_links_in_force(wedge):
    sc = core.Scenario.from_preset(wedge)
    links = tl.links_at(sc.A, sc.B)
    assert links == [(None, 0), (None, 1), (0, 2), (1, 3)]
    assert [tl.link_label(x) for x in links] == ["L → R1", "L → R2", "R1 → R3", "R2 → R4"]


# ------------------------------------------------------------------------------------------ editing

def test_edit_and_delete_entries(wedge):
    p = tl.drop_link_here(wedge, 20.0, None, 1)
    p = tl.edit_entry(p, "events", 1, t=22.06, weight=0.5)
    assert (p.events[1].t, p.events[1].weight) == (pytest.approx(22.1), 0.5)
    assert tl.entries(p)[0].text == "the leader pins R2 with b_2 = 0.5"
    p = tl.edit_entry(p, "events", 1, robot=3)
    assert p.events[1].pin == 4
    _refused(lambda: tl.edit_entry(p, "events", 0, weight=1.0), "events.0.weight: a 'formation' event has no weight")
    _refused(lambda: tl.edit_entry(p, "events", 1, weight=-1.0), "weight")
    _refused(lambda: tl.edit_entry(p, "events", 5, t=1.0), "no entry 6")
    moved = tl.set_formation(tl.edit_entry(p, "events", 0, t=10.0), 0)
    assert moved.events[0].t == 10.0
    q = tl.remove_entry(p, "events", 1)
    assert len(q.events) == 1
    empty = tl.remove_entry(q, "events", 0)
    assert "events" not in json.loads(empty.to_json())       # no empty list left in the file
    assert core.Scenario.from_preset(empty).timeline is None  # so the run is the plain one


def test_schedule_table_rows_sorted_and_checked():
    p = _p("figure8-paper.json")
    p = tl.add_schedule_row(p, 10.0)                      # the twist in force there: nothing changes
    assert [(r.t, r.v, r.omega) for r in p.leader.schedule] == [(10.0, 0.4, 0.2), (31.4, 0.4, -0.2)]
    v, w = core.Scenario.from_preset(p).timeline.twists(628)
    v0, w0 = core.Scenario.from_preset(_p("figure8-paper.json")).timeline.twists(628)
    assert np.array_equal(v, v0) and np.array_equal(w, w0)
    p = tl.set_schedule_row(p, 0, 40.0, 0.3, 0.0)         # moved past row 2: the table stays in time order
    assert [(r.t, r.v, r.omega) for r in p.leader.schedule] == [(31.4, 0.4, -0.2), (40.0, 0.3, 0.0)]
    _refused(lambda: tl.add_schedule_row(p, 40.0), "leader.schedule.2.t: there is a row at 40 s already")
    _refused(lambda: tl.set_schedule_row(p, 1, 63.0, 0.3, 0.0), "leader.schedule.1.t: 63 s is at or after the end")
    assert tl.next_row_time(p, 12.3) == 12.3
    assert tl.next_row_time(p, 0.0) == pytest.approx((40.0 + 62.8) / 2, abs=0.051)
    assert "schedule" not in json.loads(tl.remove_entry(tl.remove_entry(p, "schedule", 1), "schedule", 0)
                                        .to_json())["leader"]


# ------------------------------------------------------------------------------------------ path templates

def _on_circle(P, c, r):
    return np.abs(np.hypot(P[:, 0] - c[0], P[:, 1] - c[1]) - r).max()


def test_figure8_template_is_two_tangent_circles(wedge):
    v, w = 0.4, 0.25
    p = tl.set_leader_path(_p("figure8-paper.json"), "Figure-8", v, w)
    (t1,) = [e.t for e in p.leader.schedule]
    assert t1 == pytest.approx(round(2 * math.pi / w / 0.1) * 0.1)
    P = core.Scenario.from_preset(p).leader_path()        # what the engine drives
    k1, r = int(round(t1 / 0.1)), v / w
    x0, y0, th0 = p.leader.pose
    c1 = (x0 - r * math.sin(th0), y0 + r * math.cos(th0))          # turning left
    assert _on_circle(P[: k1 + 1], c1, r) < 1e-9
    x1, y1, th1 = P[k1]
    c2 = (x1 + r * math.sin(th1), y1 - r * math.cos(th1))          # then right: the other side
    assert _on_circle(P[k1:], c2, r) < 1e-9
    assert np.hypot(c1[0] - c2[0], c1[1] - c2[1]) == pytest.approx(2 * r, rel=1e-9)   # tangent circles


def test_other_templates(wedge):
    v, w = 0.4, 0.25
    s = tl.set_leader_path(wedge, "S-curve", v, w)
    assert [(e.t, e.omega) for e in s.leader.schedule] == [(pytest.approx(12.6), -w), (pytest.approx(25.1), 0.0)]
    P = core.Scenario.from_preset(s).leader_path()
    assert np.ptp(P[251:, 2]) < 1e-12                     # straight at the end: the heading holds
    st = tl.set_leader_path(wedge, "Straight then turn", v, w)
    assert st.leader.omega == 0.0 and [(e.t, e.omega) for e in st.leader.schedule] == [(20.0, w)]
    P = core.Scenario.from_preset(st).leader_path()
    assert np.ptp(P[:201, 2]) < 1e-12 and np.allclose(np.diff(P[:201, 0]), v * 0.1)
    c = tl.set_leader_path(st, "Circle", 0.3, 0.5)
    assert c.leader.schedule is None and (c.leader.v, c.leader.omega) == (0.3, 0.5)
    before = wedge.to_json()
    _refused(lambda: tl.set_leader_path(wedge, "Figure-8", v, 0.1), "duration: the Figure-8", "62.8 s")
    _refused(lambda: tl.set_leader_path(wedge, "Circle", v, 0.0), "leader.omega: turn rate 0")
    _refused(lambda: tl.set_leader_path(wedge, "Spiral", v, 0.2), "unknown template")
    assert wedge.to_json() == before


# ------------------------------------------------------------------------------------------ plots

def test_vertical_lines():
    x = np.linspace(0.0, 10.0, 11)
    y1, y2 = 2 * x + 1, np.where(x > 5, np.nan, -x)
    x2, ys = tl.vertical_lines(x, [y1, y2], [2.5, 7.0, 7.0, 11.0, -1.0])   # a repeat and two outside the data
    assert len(x2) == len(x) + 4 and np.all(np.diff(x2) >= 0)
    assert np.array_equal(ys[0], 2 * x2 + 1)              # the line through the inserted samples, exactly
    line = ys[-1]
    assert np.isfinite(line).all()                        # no NaN: uPlot would take it for a number
    # on its own scale [0, 1] the series is outside the plot except where it jumps across it: at the times
    jumps = np.flatnonzero(np.diff(line) != 0)
    assert x2[jumps].tolist() == [2.5, 7.0] and np.array_equal(x2[jumps + 1], x2[jumps])
    assert set(line) == {tl.LOW, tl.HIGH} and tl.LOW < 0 and tl.HIGH > 1
    x3, ys3 = tl.vertical_lines(x, [y1], [])
    assert np.array_equal(x3, x) and (ys3[-1] == tl.LOW).all()


# ------------------------------------------------------------------------------------------ in a session

def _e1_drawn(s, columns, t):
    """Whether the e1 plot (re-made when the design gains a timeline: look it up anew) shows columns columns
    up to time t (s)."""
    d = s.views.panels.plots.plots["e1"].data
    return len(d) == columns and abs(d[0][-1] - t) < 1e-6         # float32 on the wire


def test_timeline_edits_in_a_session_undo_and_refusals():
    s, server = _session(_p("wedge-to-line.json"))
    try:
        for _ in range(3):
            s.post(it.Step())
        s.post(it.AddEventHere("fail", robot=1))
        assert s.wait_idle(60)
        assert s.sim_k == 3 and [(e.t, e.fail) for e in s.preset.events[1:]] == [(pytest.approx(0.3), 2)]
        es = tl.entries(s.preset)
        assert es[s.view.event].kind == "fail"            # the new change is the one chosen
        panel = s.views.panels.timeline
        assert panel.event.value.startswith("1 · t = 0.3 s · R2 fails")
        assert "**0.3 s** · R2 fails" in panel.listing.content
        saved = s.preset.to_json()
        s.post(it.EditEvent(t=99.0))
        assert s.wait_idle(60)
        assert s.preset.to_json() == saved
        title, body = s.notifications[-1]
        assert title == "Refused: Timeline entry" and "events.1.t: 99 s is at or after the end" in body
        s.post(it.EditEvent(t=5.0))
        s.post(it.ApplyLeaderPath("S-curve", 0.4, 0.25))
        assert s.wait_idle(60)
        assert s.preset.events[1].t == 5.0 and len(s.preset.leader.schedule) == 2
        assert [e.t for e in tl.entries(s.preset)] == [5.0, pytest.approx(12.6), pytest.approx(25.1), 30.0]
        assert len(panel.rows) == 2 and panel.rows[0].value == (12.6, 0.4, -0.25)
        s.post(it.SelectEvent(0))
        s.post(it.RemoveEvent())
        assert s.wait_idle(60)
        assert len(s.preset.events) == 1 and s.preset.events[0].formation is not None
        s.post(it.Undo())
        assert s.wait_idle(60)
        assert [e.fail for e in s.preset.events] == [None, 2]
        # the plots carry the change series: one more column, lines at the change times up to now
        for _ in range(3):
            s.post(it.Step())
        assert s.wait_idle(60)
        _wait(lambda: _e1_drawn(s, 7, 0.6), 20)        # drawn by the worker (at most 4 times a second)
        data = s.views.panels.plots.plots["e1"].data
        assert len(data) == 1 + 4 + 1 + 1                  # t, R1..R4, the changes, the shown-time line
        assert (data[-2] == tl.LOW).all()                  # no change has happened yet at t = 0.6 s: no line
        assert not s.errors, s.errors
    finally:
        s.close()
        server.stop()


def test_plots_draw_a_line_at_a_change_that_happened():
    p = tl.fail_here(_p("wedge-to-line.json"), 0.2, 0)
    s, server = _session(p)
    try:
        for _ in range(5):
            s.post(it.Step())
        assert s.wait_idle(60)
        _wait(lambda: _e1_drawn(s, 7, 0.5), 20)
        t, *cols, line, shown = s.views.panels.plots.plots["e1"].data     # last: the shown-time line
        assert (shown == tl.LOW).all()                     # the slider shows now: no line
        jumps = np.flatnonzero(np.diff(line) != 0)
        assert np.allclose(t[jumps], [0.2]) and t[jumps + 1][0] == t[jumps][0]   # one vertical line at 0.2 s
        assert line[0] == tl.LOW and line[-1] == tl.HIGH
        assert s.views.panels.plots.plots["e1"].scales["changes"]["range"] == (0.0, 1.0)
        # the scene marks the change on the leader's planned path
        ov = s.views.timeline
        assert ov.path.visible and ov.marks.visible and [lab.text for lab in ov.labels] == ["0.2 s", "30 s"]
        assert not s.errors, s.errors
    finally:
        s.close()
        server.stop()


def test_here_buttons_and_schedule_rows_in_a_session():
    s, server = _session(_p("figure8-paper.json"))
    try:
        panel = s.views.panels.timeline
        assert s.wait_idle(60)
        assert panel.link.options[0] == "L → R1" and panel.links[0] == (None, 0)
        s.post(it.AddScheduleRow())                      # at t = 0: halfway from the last row to the end
        assert s.wait_idle(60)
        assert [e.t for e in s.preset.leader.schedule] == [31.4, pytest.approx(47.1)]
        assert len(panel.rows) == 2
        s.post(it.RemoveScheduleRow())
        for _ in range(4):
            s.post(it.Step())
        assert s.wait_idle(60)
        s.post(panel.link_intent())                      # drop L → R1 at t = 0.4 s
        s.post(it.AddEventHere("formation", pattern="Line", spacing=0.2))
        assert s.wait_idle(60)
        assert [e.t for e in s.preset.leader.schedule] == [31.4]
        evs = s.preset.events
        assert (evs[0].t, evs[0].pin, evs[0].weight) == (pytest.approx(0.4), 1, 0.0)
        assert np.allclose(evs[1].formation, [(0.0, -0.2 * k) for k in range(1, 6)], atol=1e-12)
        # the run now has no spanning tree (R1 was the only one pinned), and the link list says so
        status = s.views.panels.run.status
        _wait(lambda: "No spanning tree: the leader cannot reach R1, R2, R3, R4, R5" in status.content, 20)
        panel.show_now(0.4)
        assert "L → R1" not in panel.link.options and "R3 → R1" in panel.link.options
        s.post(it.AddEventHere("fail", robot=7))         # there is no R8: refused, design unchanged
        assert s.wait_idle(60)
        assert len(s.preset.events) == 2 and s.notifications[-1][0] == "Refused: Fail R8 at 0.4 s"
        assert "events.fail: there is no R8 (followers are R1..R5)" in s.notifications[-1][1]
        assert not s.errors, s.errors
    finally:
        s.close()
        server.stop()


def test_adding_and_removing_followers_keeps_the_events_consistent(wedge):
    from app.gui import design_edits as de
    p = tl.drop_link_here(tl.fail_here(tl.fail_here(wedge, 10.0, 1), 12.0, 3), 14.0, 1, 3)   # R2, R4, R2 → R4
    p = tl.drop_link_here(p, 16.0, 2, 3)                                                     # R3 → R4
    q = de.add_follower(p)                              # refused before: the pattern had 4 slots for 5
    assert len(q.events[0].formation) == 5 and tuple(q.events[0].formation[4]) == tuple(q.followers[4].offset)
    r = de.remove_follower(p, 1)                        # R2 goes: its failure and its link with it
    assert [e.kind for e in r.events] == ["formation", "fail", "edge"]
    assert r.events[0].formation == [wedge.events[0].formation[k] for k in (0, 2, 3)]
    assert r.events[1].fail == 3 and r.events[2].edge == [2, 3]      # R4 is R3 now, R3 is R2
