"""Bodies and obstacles in real headless Chromium: an obstacle dragged with the mouse in 'Obstacles' mode,
the contact in the status and as a red mark on the canvas, the Bodies switch and Undo.

The page is driven with the mouse; the server-side session is the oracle.
"""
from __future__ import annotations

import numpy as np
import pytest
from browser_util import dismiss_webgl_toast, project, row, wait_for
from test_browser_lecture import STATUS_JS, checkbox, play_until
from test_browser_lecture import load as lecture_load

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


def load(page, s, filename):
    lecture_load(page, s, filename, speed="8x")


def obstacle_shown(page):
    boxes = row(page, "Obstacle centre (m)").locator("input")
    return np.array([float(boxes.nth(0).input_value()), float(boxes.nth(1).input_value())])


def open_bodies(page):
    if not row(page, "Bodies").count() or not row(page, "Bodies").first.is_visible():
        page.get_by_text("Bodies and obstacles", exact=True).first.click()
    row(page, "Bodies").first.wait_for(state="visible")


def test_drag_an_obstacle_with_the_mouse(tab):
    from app.gui import intents as it
    from app.gui.look import GIZMO_PX, Z_SLOT_GIZMO
    page, s = tab
    dismiss_webgl_toast(page)
    load(page, s, "paper-bodies-no-avoid.json")
    row(page, "Drag").get_by_role("button", name="Obstacles", exact=True).click()
    wait_for(lambda: s.wait_idle() and s.view.drag_mode == "Obstacles", 20, what="Obstacles mode")
    assert s.views.scene.obstacles[0].gizmo.visible
    s.post(it.SetView("run"))
    s.wait_idle()
    page.wait_for_timeout(800)
    c0 = np.array(s.preset.safety.obstacles[0].center)
    u, v = project(s.client, (c0[0], c0[1], Z_SLOT_GIZMO))
    h = GIZMO_PX / 7 * 1.7                  # the centre of the gizmo's XY square, in screen pixels
    page.mouse.move(u + h, v - h)
    page.wait_for_timeout(300)
    page.mouse.down()
    page.mouse.move(u + h + 50, v - h + 40, steps=15)
    page.mouse.up()
    wait_for(lambda: s.wait_idle() and not s.view.held and
             np.abs(np.array(s.preset.safety.obstacles[0].center) - c0).max() > 0.05, 30, what="the obstacle moved")
    c1 = np.array(s.preset.safety.obstacles[0].center)
    assert c1[0] > c0[0] and c1[1] < c0[1]          # right and down on the screen: +x, -y from above
    open_bodies(page)
    wait_for(lambda: np.abs(obstacle_shown(page) - c1).max() < 0.06, 20, what="the new centre in the boxes")
    assert s.undo.counts[0] >= 1
    row(page, "Edit").get_by_role("button", name="Undo", exact=True).click()
    wait_for(lambda: s.wait_idle() and np.allclose(s.preset.safety.obstacles[0].center, c0), 20,
             what="the drag undone")


def test_contact_in_the_status_and_on_the_canvas(tab):
    page, s = tab
    load(page, s, "paper-bodies-no-avoid.json")
    play_until(page, s, lambda: s.sim_t >= 0.5, what="t = 0.5 s")
    first = s.live.contacts[0]
    assert first.words == "R2 and the leader touch" and abs(first.t - 0.1) < 1e-9
    wait_for(lambda: "CONTACT: R2 and the leader touch at 0.1 s" in (page.evaluate(STATUS_JS) or ""), 20,
             what="the contact in the status")
    from app.gui import intents as it
    s.post(it.SetView("run"))              # the whole run: the start, where the contact was, is in view
    s.wait_idle()
    page.wait_for_timeout(1500)
    u, v = project(s.client, (first.xy[0], first.xy[1], 0.016))
    shot = page.screenshot()
    import io

    from PIL import Image
    img = np.asarray(Image.open(io.BytesIO(shot)).convert("RGB")).astype(int)
    r = 12
    win = img[int(v) - r:int(v) + r, int(u) - r:int(u) + r]
    red = (win[..., 0] > 180) & (win[..., 1] < 90) & (win[..., 2] < 90)
    assert red.sum() >= 4, f"no red mark near ({u:.0f}, {v:.0f})"


def test_bodies_switch_and_undo(tab):
    page, s = tab
    load(page, s, "paper-bodies.json")
    open_bodies(page)
    box = checkbox(page, "Bodies")
    assert box.is_checked()
    box.click()
    wait_for(lambda: s.wait_idle() and s.preset.safety is None, 20, what="bodies off")
    assert not s.views.scene.discs.visible and not s.views.scene.obstacles
    row(page, "Edit").get_by_role("button", name="Undo", exact=True).click()
    wait_for(lambda: s.wait_idle() and s.preset.safety is not None and len(s.preset.safety.obstacles) == 1, 20,
             what="bodies and the obstacle back")
    wait_for(lambda: box.is_checked(), 20, what="the box checked again")
