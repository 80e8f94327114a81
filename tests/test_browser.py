"""End-to-end tests of the browser GUI in real headless Chromium (Playwright, Debian chromium).

One designer (port=0) and one browser per module. The server-side session state
(designer.sessions[client_id]) is the oracle; the page is driven with the mouse and keyboard.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from browser_util import click_run, goto_tab, notification, open_page, project, reset, row, wait_for

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


# ------------------------------------------------------------------------------------------ (1)

def test_page_loads_with_paper_preset(tab, designer):
    page, s = tab
    assert len(s.preset.followers) == 5
    assert s.preset.name == "Paper, Section VI"
    page.get_by_text("Paper, Section VI").first.wait_for()
    # the graph editor has one row per receiver
    goto_tab(page, "Graph")
    for i in range(1, 6):
        row(page, f"R{i} ←").wait_for()
    page.get_by_text("Spanning tree:").first.wait_for()
    goto_tab(page, "Design")
    assert not s.errors, s.errors


# ------------------------------------------------------------------------------------------ (2)

def test_play_moves_robots_and_fills_plots(tab):
    page, s = tab
    reset(page, s)
    p0 = s.poses.copy()
    click_run(page, "Play")
    wait_for(lambda: s.sim_t > 1.0, 60, what="the simulation to advance")
    click_run(page, "Pause")
    wait_for(lambda: not s.playing, 10, what="pause")
    assert s.sim_k > 0
    assert np.abs(s.poses - p0).max() > 1e-3, "robots did not move"
    # server-side plot data and the uPlot canvases in the page
    plots = s.views.panels.plots.plots
    wait_for(lambda: len(plots["e1"].data[0]) > 5, 20, what="plot data")
    for k in ("e1", "e2a", "e2b", "v", "w", "shape", "iters", "rounds"):
        d = plots[k].data
        assert len(d[0]) > 5 and all(len(c) == len(d[0]) for c in d), k
    goto_tab(page, "Plots")
    wait_for(lambda: page.locator(".uplot canvas").count() >= 8, 20, what="uPlot canvases")
    page.get_by_text("e1: heading consensus error").first.wait_for()
    goto_tab(page, "Design")
    reset(page, s)
    assert np.allclose(s.poses, p0)


# ------------------------------------------------------------------------------------------ (3) + (8)

def test_drag_slot_changes_offset_and_prediction_latency(tab):
    from app.gui import intents as it
    from app.gui.look import GIZMO_PX, Z_SLOT_GIZMO
    page, s = tab
    reset(page, s)
    s.post(it.SetView("run"))
    s.wait_idle()
    page.wait_for_timeout(800)
    wait_for(lambda: s.pred_gen_drawn == s.pred_gen_requested and s.pred_gen_drawn > 0, 60,
             what="the first prediction")
    before = json.loads(s.preset_json())
    off0 = np.array(s.preset.followers[0].offset)
    L = s.sim.leader
    u, v = project(s.client, (L[0] + off0[0], L[1] + off0[1], Z_SLOT_GIZMO))
    h = GIZMO_PX / 7 * 1.7                 # centre of the XY-plane square, in screen pixels
    u, v = u + h, v - h
    drawn_before = s.pred_gen_drawn
    n_lat = len(s.latencies)
    page.mouse.move(u, v)
    page.wait_for_timeout(300)
    page.mouse.down()
    page.mouse.move(u - 40, v - 30, steps=15)
    page.mouse.up()
    wait_for(lambda: ("end", 0) in s.drag_events, 30, what="the drag end event")
    s.wait_idle()
    off1 = np.array(s.preset.followers[0].offset)
    assert np.abs(off1 - off0).max() > 0.05, (off0, off1, s.drag_events[-5:])
    assert off1[0] < off0[0] and off1[1] > off0[1]          # left and up on screen = -x, +y
    after = json.loads(s.preset_json())
    assert after["followers"][1:] == before["followers"][1:]
    assert after["followers"][0]["pose"] == before["followers"][0]["pose"]
    # the predicted trajectories are redrawn for the new pattern
    lat = wait_for(lambda: len(s.latencies) > n_lat and s.latencies[-1], 60, what="the new prediction")
    assert s.pred_gen_drawn > drawn_before
    print(f"\n[latency] slot drag end -> predicted trajectories drawn: {lat:.3f} s")
    assert lat < 10.0


# ------------------------------------------------------------------------------------------ (4)

def test_unpinning_shows_no_spanning_tree(tab):
    page, s = tab
    goto_tab(page, "Graph")
    assert list(s.preset.graph.B) == [1, 0, 0, 0, 0]
    row(page, "Leader →").get_by_role("button", name="●1", exact=True).click()
    wait_for(lambda: s.preset.graph.B[0] == 0, 20, what="B[0] = 0")
    page.get_by_text("No spanning tree: the leader cannot reach R1, R2, R3, R4, R5").first.wait_for()
    # the analysis tab says so in words too
    goto_tab(page, "Analysis")
    page.get_by_text("Spanning tree: NO").first.wait_for()
    # restore
    goto_tab(page, "Graph")
    row(page, "Leader →").get_by_role("button", name="○1", exact=True).click()
    wait_for(lambda: s.preset.graph.B[0] == 1, 20, what="B[0] = 1")
    page.get_by_text("Spanning tree: yes").first.wait_for()
    goto_tab(page, "Design")


def test_large_formation_edits_one_row_of_the_matrix(tab):
    """Beyond MATRIX_MAX followers the Graph tab lists every receiver's in-neighbours and edits one row,
    chosen in 'Edit row' (guards GraphPanel.rebuild / the ChooseAdjRow intent through the real page)."""
    from app.gui import design_edits as gd
    from app.gui import intents as it
    page, s = tab
    label = next(lab for lab, path in gd.bundled_presets() if path.name == "large-16.json")
    s.post(it.LoadBundled(label))
    wait_for(lambda: s.wait_idle() and len(s.preset.followers) == 16, 30, what="the 16-robot preset")
    goto_tab(page, "Graph")
    page.get_by_text("R16\u00a0←\u00a0R8").first.wait_for()
    assert page.get_by_text("R3 ←", exact=True).count() == 0           # no row per receiver
    row(page, "Edit row").locator("input").first.click()
    page.get_by_role("option", name="R7", exact=True).click()
    wait_for(lambda: s.views.panels.graph.rows_shown == [6], 20, what="row R7 chosen")
    row(page, "R7 ←").get_by_role("button", name="○12", exact=True).click()
    wait_for(lambda: gd.adjacency(s.preset)[6, 11] == 1, 20, what="R7 listening to R12")
    page.get_by_text("R7\u00a0←\u00a0R3,\u00a0R12").first.wait_for()
    row(page, "R7 ←").get_by_role("button", name="●12", exact=True).wait_for()
    assert not s.errors, s.errors
    s.post(it.LoadBundled(next(lab for lab, path in gd.bundled_presets() if path.name == "paper-section-vi.json")))
    wait_for(lambda: s.wait_idle() and len(s.preset.followers) == 5, 30, what="the paper's preset again")
    goto_tab(page, "Design")


# ------------------------------------------------------------------------------------------ (5)

def _upload(page, s, name, data: bytes):
    goto_tab(page, "Presets")
    page.locator(f"[id='{s.views.panels.presets.upload_input_id}']").set_input_files(
        files=[{"name": name, "mimeType": "application/json", "buffer": data}])


def test_invalid_upload_is_refused(tab):
    page, s = tab
    before = s.preset_json()
    bad = json.loads(before)
    bad["mpc"]["Nu"] = bad["mpc"]["N"] + 2
    _upload(page, s, "bad-horizon.json", json.dumps(bad).encode())
    note = notification(page, "Refused: bad-horizon.json")
    note.first.wait_for()
    assert "Nu" in note.first.inner_text()
    s.wait_idle()
    assert s.preset_json() == before
    _upload(page, s, "broken.json", b'{"schema_version": 1, "name": ')
    note = notification(page, "Refused: broken.json")
    note.first.wait_for()
    assert "invalid JSON" in note.first.inner_text()
    s.wait_idle()
    assert s.preset_json() == before
    assert not s.errors, s.errors
    goto_tab(page, "Design")


# ------------------------------------------------------------------------------------------ (6)

def test_save_then_load_round_trips(tab, tmp_path):
    page, s = tab
    goto_tab(page, "Presets")
    with page.expect_download(timeout=30000) as dl:
        page.get_by_role("button", name="Save JSON").click()
    path = tmp_path / "saved.json"
    dl.value.save_as(path)
    saved = path.read_bytes()
    assert saved.decode() == s.preset_json()
    # change the design, then load the saved file: the same design comes back
    goto_tab(page, "Graph")
    row(page, "Topology").get_by_role("button", name="Complete", exact=True).click()
    wait_for(lambda: s.preset_json() != saved.decode(), 20, what="the topology change")
    _upload(page, s, "saved.json", saved)
    wait_for(lambda: s.preset_json() == saved.decode(), 20, what="the loaded design")
    notification(page, "Preset loaded").first.wait_for()
    goto_tab(page, "Design")


def test_download_run_csv(tab, tmp_path):
    """The 'Download run (CSV)' button hands the browser the run so far in trajectory.csv format."""
    from app.outputs.files import CSV_HEADER
    page, s = tab
    reset(page, s)
    for _ in range(4):
        click_run(page, "Step")
    wait_for(lambda: s.wait_idle() and s.sim_k == 4, 30, what="four steps")
    goto_tab(page, "Presets")
    with page.expect_download(timeout=30000) as dl:
        page.get_by_role("button", name="Download run (CSV)").click()
    assert dl.value.suggested_filename == "Paper-Section-VI-run.csv"
    path = tmp_path / "run.csv"
    dl.value.save_as(path)
    lines = path.read_text().splitlines()
    M = len(s.preset.followers)
    assert lines[0] == CSV_HEADER and len(lines) == 1 + 5 * (M + 1)
    assert lines[-1].split(",")[:2] == ["0.4", f"R{M}"]
    reset(page, s)
    goto_tab(page, "Design")


# ------------------------------------------------------------------------------------------ (7)

def test_two_tabs_are_independent(tab, browser, designer):
    page1, s1 = tab
    reset(page1, s1)
    page2, s2 = open_page(browser, designer)
    try:
        assert s1 is not s2
        design2 = s2.preset_json()
        click_run(page1, "Play")
        wait_for(lambda: s1.sim_t > 0.5, 60, what="tab 1 to run")
        # an edit in tab 1 (while it runs) leaves tab 2 alone
        goto_tab(page1, "Graph")
        row(page1, "Topology").get_by_role("button", name="Star", exact=True).click()
        wait_for(lambda: list(s1.preset.graph.B) == [1] * 5, 20, what="the star topology in tab 1")
        click_run(page1, "Pause")
        s2.wait_idle()
        assert s2.sim_t == 0.0 and s2.sim_k == 0 and not s2.playing
        assert s2.preset_json() == design2
        assert list(s2.preset.graph.B) == [1, 0, 0, 0, 0]
        page2.get_by_text("t = 0.0 s").first.wait_for()
    finally:
        page2.context.close()
    # a closed tab frees its session
    wait_for(lambda: s2.closed and not s2.worker.is_alive(), 30, what="the closed tab's session to stop")
    assert s2.client_id not in designer.sessions
    goto_tab(page1, "Design")


def test_reconnecting_tab_gets_a_fresh_working_session(browser, designer):
    page, s_old = open_page(browser, designer)
    try:
        before = set(designer.sessions)
        page.reload()
        page.get_by_role("tab", name="Design").wait_for()
        new = wait_for(lambda: sorted(set(designer.sessions) - before), 60, what="a session for the reloaded tab")
        s_new = designer.sessions[new[-1]]
        assert s_new is not s_old and s_new.client_id != s_old.client_id
        wait_for(lambda: s_old.closed and not s_old.worker.is_alive(), 30, what="the old session to stop")
        assert s_old.client_id not in designer.sessions
        assert s_new.sim_k == 0 and s_new.preset.name == "Paper, Section VI"
        click_run(page, "Play")
        wait_for(lambda: s_new.sim_t > 0.3, 60, what="the fresh session to run")
        click_run(page, "Pause")
    finally:
        page.context.close()
