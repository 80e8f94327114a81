"""The lecture features in real headless Chromium: plots' time axis after a change of units, the analysis
without a spanning tree, watching a diverging run, undo / redo, pattern templates, click-to-edge,
presentation mode, log scales, the Help tab, the stability curve; screenshots for a projector.

One page (the module's ``tab``) in test order: the first test needs the Plots tab never opened before.
The page is driven with the mouse and keyboard; the server-side session is the oracle.
"""
from __future__ import annotations

import json
import re
import time

import numpy as np
import pytest
from browser_util import (
    clear_notifications,
    click_run,
    dismiss_webgl_toast,
    goto_tab,
    notification,
    project,
    reset,
    row,
    wait_for,
)

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")

PAPER, HOLD, HOLD_R1000 = "paper-section-vi.json", "paper-hold.json", "paper-hold-r1000.json"

# the run bar's status markdown: the block whose first paragraph reads "t = 1.2 s / 30 s · ..."
STATUS_JS = r"""() => { const p = [...document.querySelectorAll('p')].find(
                          p => /^t = -?[0-9.]+ s \//.test(p.textContent.trim()));
                        return p ? p.parentElement.innerText : null; }"""
TAB_TEXT_JS = """() => { const tab = document.querySelector('[role=tab]');
                            return tab ? tab.parentElement.parentElement.innerText : null; }"""
LABEL_FONT_JS = """(text) => { const l = [...document.querySelectorAll('label')].find(
                                 l => l.textContent.trim() === text);
                               return l ? parseFloat(getComputedStyle(l).fontSize) : null; }"""


# ------------------------------------------------------------------------------------------ helpers

def bundled_label(filename):
    from app.gui import design_edits as gd
    return next(lab for lab, path in gd.bundled_presets() if path.name == filename)


def load(page, s, filename=PAPER, speed="1x"):
    """Load a bundled preset, back at t = 0 at the speed (1x), notifications closed, the Design tab shown."""
    from app.gui import intents as it
    label = bundled_label(filename)
    s.post(it.SetSpeed(speed))
    s.post(it.LoadBundled(label))
    wait_for(lambda: s.wait_idle() and s.notifications and s.notifications[-1] == ("Preset loaded", label), 30,
             what=f"{filename} loaded")
    reset(page, s)
    clear_notifications(page)
    goto_tab(page, "Design")


def status_text(page):
    return page.evaluate(STATUS_JS) or ""


def tab_text(page):
    """The text of the tab group (the tab names and the shown tab's content)."""
    return page.evaluate(TAB_TEXT_JS) or ""


def label_font(page, text):
    return page.evaluate(LABEL_FONT_JS, text)


def checkbox(page, label):
    return row(page, label).locator("input[type=checkbox]")


def robot_shown(page):
    return row(page, "Robot").locator("input").first.input_value()


def slot_shown(page):
    boxes = row(page, "Slot offset (m)").locator("input")
    return np.array([float(boxes.nth(0).input_value()), float(boxes.nth(1).input_value())])


def play_until(page, s, pred, timeout=60, what="the run"):
    """Press Play, poll pred() tightly, press Pause; returns when the run is paused. Pause is clicked with
    the mouse where the button is: a locator's click waits ~2 s for the panel to be 'stable' while the run
    plays (measured: t 10.2 -> 23.7 s at 8x), a mouse click lands in ~0.1 s."""
    bb = row(page, "Run").get_by_role("button", name="Pause", exact=True).bounding_box()
    click_run(page, "Play")
    wait_for(lambda: pred() or not s.playing and s.sim_k > 0, timeout, interval=0.01, what=what)
    t_seen, w0 = s.sim_t, time.monotonic()
    if s.playing:
        page.mouse.click(bb["x"] + bb["width"] / 2, bb["y"] + bb["height"] / 2)
    wait_for(lambda: not s.playing and s.wait_idle(), 20, what="pause")
    print(f"\n[pause] asked at t = {t_seen:.2f} s, paused at t = {s.sim_t:.2f} s "
          f"({time.monotonic() - w0:.2f} s later)")


def drag_slot(page, s, i, du=-40.0, dv=-30.0):
    """Drag follower i's slot gizmo by (du, dv) screen pixels in the whole-run view (as in test_browser)."""
    from app.gui import intents as it
    from app.gui.look import GIZMO_PX, Z_SLOT_GIZMO
    s.post(it.SetView("run"))
    s.wait_idle()
    page.wait_for_timeout(800)
    L = s.sim.leader
    off = s.preset.followers[i].offset
    u, v = project(s.client, (L[0] + off[0], L[1] + off[1], Z_SLOT_GIZMO))
    h = GIZMO_PX / 7 * 1.7                  # centre of the XY-plane square, in screen pixels
    u, v = u + h, v - h
    n = len(s.drag_events)
    page.mouse.move(u, v)
    page.wait_for_timeout(300)
    page.mouse.down()
    page.mouse.move(u + du, v + dv, steps=15)
    page.mouse.up()
    wait_for(lambda: any(ph == "end" for ph, _ in s.drag_events[n:]), 30, what="the drag's end")
    s.wait_idle()
    return {r for _, r in s.drag_events[n:]}


def open_templates(page):
    if not row(page, "Shape").count() or not row(page, "Shape").first.is_visible():
        page.get_by_text("Pattern templates", exact=True).first.click()
    row(page, "Shape").first.wait_for(state="visible")


# ------------------------------------------------------------------------------------------ (1)

def test_plot_time_axis_after_units_change(tab):
    """Before the fix a plot re-made for its new title ('(mrad)') kept the old chart's time range: an
    8.8 s run drawn on 0..100 s. The x under the mouse at 95% of the width must be ~0.95 t.
    At 'max' this machine runs the whole 30 s before a click on Pause lands (measured: paused at t = 30.0),
    so the run plays at 8x: t > 10 s is reached in about 1.3 s and the units still change during the run."""
    from app.gui import intents as it
    page, s = tab
    load(page, s, HOLD_R1000)
    s.post(it.SetSpeed("8x"))
    s.wait_idle()
    play_until(page, s, lambda: s.sim_t > 10.0, what="t > 10 s")
    t_end = s.sim_t
    assert 10.0 < t_end < s.preset.duration, t_end
    wait_for(lambda: "(mrad)" in s.views.panels.plots.plots["e1"].title, 10, what="the e1 title in mrad")
    page.wait_for_timeout(600)              # the last plot update (4 Hz) after the pause
    goto_tab(page, "Plots")
    charts = page.locator(".uplot:visible")
    wait_for(lambda: charts.count() >= 3, 20, what="the uPlot charts")
    wait_for(lambda: "(mrad)" in charts.nth(0).locator(".u-title").inner_text(), 10,
             what="'(mrad)' in the e1 plot's title")
    for k in range(3):
        chart = charts.nth(k)
        chart.scroll_into_view_if_needed()
        over = chart.locator(".u-over")
        bb = over.bounding_box()
        page.mouse.move(bb["x"] + 0.95 * bb["width"], bb["y"] + 0.5 * bb["height"])
        page.wait_for_timeout(300)
        entry = chart.locator(".u-legend .u-series").first
        txt = wait_for(lambda e=entry: re.search(r"t \(s\)\s*(-?[0-9.]+)", e.inner_text()), 10,
                       what=f"a time in plot {k}'s legend")
        shown = float(txt.group(1))
        title = chart.locator(".u-title").inner_text()
        print(f"\n[plot {k}] {title!r}: t at 95% = {shown} (run at {t_end:.2f} s)")
        assert abs(shown - 0.95 * t_end) <= 0.15 * 0.95 * t_end, (title, shown, t_end)
    page.mouse.move(5, 5)
    goto_tab(page, "Design")


# ------------------------------------------------------------------------------------------ (2)

def test_hold_without_spanning_tree_is_marginal_not_divergent(tab):
    page, s = tab
    load(page, s, HOLD_R1000)
    goto_tab(page, "Graph")
    assert list(s.preset.graph.B) == [1, 0, 0, 0, 0]
    row(page, "Leader →").get_by_role("button", name="●1", exact=True).click()
    wait_for(lambda: s.wait_idle() and s.preset.graph.B[0] == 0, 20, what="R1 unpinned")
    goto_tab(page, "Analysis")
    text = wait_for(lambda: (t := tab_text(page)) and "marginal" in t and t, 20, what="'marginal' in the analysis")
    assert "cannot reach" in text, text
    assert "DIVERGES" not in text, text
    assert "raise R" not in text, text
    load(page, s, PAPER)


# ------------------------------------------------------------------------------------------ (3)

def _stop_diverging(page, s):
    from app.gui import intents as it
    s.post(it.SetSpeed("max"))
    s.wait_idle()
    click_run(page, "Play")
    wait_for(lambda: "stopped: diverging" in status_text(page), 60, what="'stopped: diverging' in the status")
    assert s.status == "stopped: diverging" and s.diverging
    notification(page, "Press Play to watch it diverge").first.wait_for(timeout=20000)


def _diverged_notes(s):
    return [n for n in s.notifications if n[0] == "The run diverged"]


def test_diverging_run_can_be_watched(tab):
    page, s = tab
    load(page, s, HOLD)
    _stop_diverging(page, s)
    k0, n0 = s.sim_k, len(_diverged_notes(s))
    clear_notifications(page)
    seen = set()
    click_run(page, "Play")
    # the server side, polled tightly: at 'max' the rest of the run takes about a second
    wait_for(lambda: s.sim_k > k0 + 30 or not s.playing and s.sim_k > k0, 60, interval=0.001,
             what="the run to go on")
    k1, notes1 = s.sim_k, len(_diverged_notes(s))
    assert k1 > k0 + 30, (k0, k1, s.status, s.message)
    assert notes1 == n0 or k1 >= s.sim.scenario.steps, s.notifications[-2:]   # none while it goes on
    wait_for(lambda: seen.add((status_text(page).splitlines() or [""])[0]) or not s.playing, 60, interval=0.01,
             what="the watched run to end")
    s.wait_idle()
    page.wait_for_timeout(1200)
    seen.add((status_text(page).splitlines() or [""])[0])
    print(f"\n[watch] stopped at k = {k0}, went on to {s.sim_k} ({s.status}); statuses seen: {sorted(seen)}")
    assert any("running (diverging)" in x or "finished" in x for x in seen), seen
    new = _diverged_notes(s)[n0:]
    page_new = notification(page, "The run diverged").count()
    assert not new and not page_new, f"a new 'The run diverged' for the watched run: {new} (page: {page_new})"


# ------------------------------------------------------------------------------------------ (4)

def test_raising_R_clears_the_divergence_message(tab):
    page, s = tab
    load(page, s, HOLD)
    _stop_diverging(page, s)
    assert re.search(r"Run stopped .*diverges", status_text(page)), status_text(page)
    goto_tab(page, "Parameters")
    box = row(page, "R: increment weight").locator("input").first
    box.click()
    box.fill("1000")
    box.press("Tab")
    wait_for(lambda: s.wait_idle() and s.preset.mpc.R == 1000.0, 20, what="R = 1000")
    wait_for(lambda: "Run stopped" not in status_text(page), 20, what="the divergence line to go")
    assert not re.search(r"Run stopped .*diverges", status_text(page))
    assert s.message == "" and not s.diverging
    load(page, s, PAPER)


# ------------------------------------------------------------------------------------------ (5)

def test_dragging_a_slot_selects_its_robot(tab):
    page, s = tab
    load(page, s, PAPER)
    assert robot_shown(page) == "R1"
    off0 = np.array(s.preset.followers[3].offset)
    robots = drag_slot(page, s, 3)
    assert robots == {3}, robots
    off1 = np.array(s.preset.followers[3].offset)
    assert np.abs(off1 - off0).max() > 0.05, (off0, off1)
    assert s.view.selected == 3
    wait_for(lambda: robot_shown(page) == "R4", 20, what="'R4' in the Robot dropdown")
    # the boxes show 2 decimals (their step is 0.01)
    wait_for(lambda: np.abs(slot_shown(page) - off1).max() < 0.0051, 20, what="R4's new offset in the boxes")


# ------------------------------------------------------------------------------------------ (6)

def test_presentation_mode(tab):
    page, s = tab
    load(page, s, PAPER)
    f0 = label_font(page, "Robot")
    assert f0
    checkbox(page, "Presentation mode").click()
    wait_for(lambda: s.wait_idle() and s.view.presentation, 20, what="presentation mode on")
    f1 = wait_for(lambda: (f := label_font(page, "Robot")) and f > f0 and f, 20, what="a larger label font")
    print(f"\n[presentation] 'Robot' label {f0}px -> {f1}px")
    assert s.view.follow
    assert s.views.scene.emphasis > 1
    checkbox(page, "Presentation mode").click()
    wait_for(lambda: s.wait_idle() and not s.view.presentation, 20, what="presentation mode off")
    wait_for(lambda: label_font(page, "Robot") == f0, 20, what="the label font back")
    assert s.views.scene.emphasis == 1.0


# ------------------------------------------------------------------------------------------ (7)

def test_undo_and_redo_a_drag(tab):
    page, s = tab
    load(page, s, PAPER)
    before = json.loads(s.preset_json())
    drag_slot(page, s, 1)
    after = json.loads(s.preset_json())
    assert after != before
    undo0 = s.undo.counts
    row(page, "Edit").get_by_role("button", name="Undo", exact=True).click()
    wait_for(lambda: s.wait_idle() and json.loads(s.preset_json()) == before, 20, what="the design before the drag")
    assert s.undo.counts == (undo0[0] - 1, undo0[1] + 1)
    row(page, "Edit").get_by_role("button", name="Redo", exact=True).click()
    wait_for(lambda: s.wait_idle() and json.loads(s.preset_json()) == after, 20, what="the drag again")
    page.get_by_text(f"Undo: {undo0[0]} · redo: 0").first.wait_for()


# ------------------------------------------------------------------------------------------ (8)

def test_line_template(tab):
    page, s = tab
    load(page, s, PAPER)
    d = s.views.panels.design
    open_templates(page)
    row(page, "Shape").locator("input").first.click()
    page.get_by_role("option", name="Line", exact=True).click()
    wait_for(lambda: d.template.value == "Line", 20, what="'Line' chosen")
    box = row(page, "Spacing (m)").locator("input").first
    box.fill("0.4")
    box.press("Tab")
    wait_for(lambda: abs(float(d.spacing.value) - 0.4) < 1e-9, 20, what="spacing 0.4")
    page.get_by_role("button", name="Apply to the slots").click()
    M = len(s.preset.followers)
    want = np.c_[np.zeros(M), -0.4 * np.arange(1, M + 1)]
    wait_for(lambda: s.wait_idle() and np.allclose([f.offset for f in s.preset.followers], want, atol=1e-9), 20,
             what="the line pattern")
    wait_for(lambda: np.abs(slot_shown(page) - want[s.view.selected]).max() < 0.0051, 20,
             what="the selected robot's new slot in the boxes")


# ------------------------------------------------------------------------------------------ (9)

def _body_px(s, i):
    from app.gui.look import Z_BODY
    x, y, th = s.poses[i]
    sz = s.views.scene.size
    c, sn = np.cos(th), np.sin(th)
    p = (x + 0.15 * sz * c, y + 0.15 * sz * sn, Z_BODY + 0.15 * sz)     # inside the arrowhead, on top
    return project(s.client, p)


def test_click_two_robots_toggles_an_edge(tab):
    from app.gui import design_edits as gd
    from app.gui import intents as it
    page, s = tab
    load(page, s, PAPER)
    s.post(it.SetView("formation"))
    s.wait_idle()
    page.wait_for_timeout(800)
    a0 = gd.adjacency(s.preset)[4, 3]
    u, v = _body_px(s, 3)
    page.mouse.click(u, v)
    wait_for(lambda: s.wait_idle() and s.view.edge_from == 3, 20, what="R4 picked as the sender by a click")
    page.get_by_text("Edge from R4").first.wait_for()
    u, v = _body_px(s, 4)
    page.mouse.click(u, v)
    wait_for(lambda: s.wait_idle() and gd.adjacency(s.preset)[4, 3] != a0, 20, what="A[4, 3] toggled")
    assert s.view.edge_from == "none"
    goto_tab(page, "Graph")
    mark = "●4" if a0 == 0 else "○4"
    row(page, "R5 ←").get_by_role("button", name=mark, exact=True).wait_for()
    load(page, s, PAPER)


# ------------------------------------------------------------------------------------------ (10)

def test_log_scale(tab):
    page, s = tab
    load(page, s, PAPER)
    goto_tab(page, "Plots")
    title = page.locator(".uplot:visible").first.locator(".u-title")
    title.wait_for()
    assert "log scale" not in title.inner_text()
    checkbox(page, "Log scale").click()
    wait_for(lambda: s.wait_idle() and s.view.log_scale, 20, what="log scale on")
    wait_for(lambda: "log scale" in page.locator(".uplot:visible").first.locator(".u-title").inner_text(), 20,
             what="'log scale' in the e1 title")
    assert page.locator(".uplot:visible").first.locator(".u-title").inner_text().startswith("e1")
    checkbox(page, "Log scale").click()
    wait_for(lambda: s.wait_idle() and not s.view.log_scale, 20, what="log scale off")
    wait_for(lambda: "log scale" not in page.locator(".uplot:visible").first.locator(".u-title").inner_text(), 20,
             what="'log scale' gone from the e1 title")
    goto_tab(page, "Design")


# ------------------------------------------------------------------------------------------ (11)

def test_help_tab(tab):
    page, s = tab
    goto_tab(page, "Help")
    text = wait_for(lambda: (t := tab_text(page)) and "A tour" in t and t, 20, what="the tour")
    assert "F = L + B" in text
    assert re.search(r"(^|\W)e1 = F", text), text
    goto_tab(page, "Design")


# ------------------------------------------------------------------------------------------ (12)

def test_stability_curve_crossing(tab):
    page, s = tab
    load(page, s, HOLD)
    goto_tab(page, "Analysis")
    m = wait_for(lambda: re.search(r"crosses 1 at R ≈ ([0-9.e+]+)", tab_text(page)), 60,
                 what="the stability note")
    assert 130 <= float(m.group(1)) <= 140, m.group(0)
    page.locator(".uplot", has_text="spectral radius against R").first.wait_for()
    load(page, s, PAPER)


# ------------------------------------------------------------------------------------------ screenshots

def _open_at(browser, designer, viewport, timeout=60.0):
    before = set(designer.sessions)
    ctx = browser.new_context(viewport=viewport)
    page = ctx.new_page()
    page.set_default_timeout(timeout * 1000)
    page.goto(f"http://127.0.0.1:{designer.port}/")
    page.get_by_role("tab", name="Design").wait_for()
    new = wait_for(lambda: sorted(set(designer.sessions) - before), timeout, what="a new session")
    s = designer.sessions[new[-1]]
    dismiss_webgl_toast(page)
    return page, s


def test_screenshots_for_a_projector(browser, designer):
    from app.gui import intents as it
    page, s = _open_at(browser, designer, {"width": 1600, "height": 900})
    try:
        page.wait_for_timeout(1500)
        clear_notifications(page)
        page.screenshot(path="/tmp/lecture_default.png")
        checkbox(page, "Presentation mode").click()
        wait_for(lambda: s.wait_idle() and s.view.presentation, 20, what="presentation mode on")
        s.post(it.SetSpeed("2x"))
        s.wait_idle()
        click_run(page, "Play")          # (paused from here: a click can land seconds late in this mode)
        wait_for(lambda: s.sim_t >= 8.0, 60, interval=0.01, what="t = 8 s")
        s.post(it.Pause())
        wait_for(lambda: s.wait_idle() and not s.playing, 20, what="pause")
        page.wait_for_timeout(1500)
        clear_notifications(page)
        page.screenshot(path="/tmp/lecture_presentation.png")
        goto_tab(page, "Plots")
        page.wait_for_timeout(1500)
        page.screenshot(path="/tmp/lecture_plots.png")
        assert not s.errors, s.errors
    finally:
        page.context.close()
