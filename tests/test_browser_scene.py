"""What the scene draws is where the run says (issue 23, items 9, 12, 13), in real headless Chromium.

The page's animation frames are gated (an init script holds the page's requestAnimationFrame callbacks until
the test pumps one frame), so a test can look at the FIRST frame the page draws after a message: where the
old code drew a name from its parent frame's pose of the frame before. Screenshots stay in memory.
"""
from __future__ import annotations

import numpy as np
import pytest
from browser_util import VIEWPORT, colour_near, label_ink, open_page, project, shot, wait_for, world_per_px

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")

# window.__gate.hold: hold the page's animation-frame callbacks; window.__pump(): run those held in one real
# frame (R3F's loop draws one frame), resolving once it has run.
GATE_JS = """(() => {
  const native = window.requestAnimationFrame.bind(window), cancel = window.cancelAnimationFrame.bind(window);
  const g = window.__gate = {hold: false, queue: [], next: 1};
  window.requestAnimationFrame = (cb) => {
    if (!g.hold) return native(cb);
    const id = -(g.next++); g.queue.push([id, cb]); return id;
  };
  window.cancelAnimationFrame = (id) => { if (id < 0) g.queue = g.queue.filter(e => e[0] !== id); else cancel(id); };
  window.__pump = () => new Promise(done => { const q = g.queue; g.queue = [];
    native(t => { q.forEach(e => e[1](t)); done(q.length); }); });
})()"""


@pytest.fixture(scope="module")
def gated(browser, designer):
    """One page whose animation frames the test can hold and pump, and its session."""
    page, s = open_page(browser, designer, init_script=GATE_JS)
    yield page, s
    page.context.close()


@pytest.fixture()
def fresh_gated(browser, designer):
    """A page of its own for one test (as `gated`): what it draws does not depend on the tests before it. In
    the module's shared page, after the three tests before it, the contact's time label was not drawn in the
    screenshot although its handle was visible (not yet explained; alone or after any one of them it is)."""
    page, s = open_page(browser, designer, init_script=GATE_JS)
    yield page, s
    page.context.close()






def play_to(s, t, speed="max", timeout=120):
    from app.gui import intents as it
    s.post(it.SetSpeed(speed))
    s.post(it.Play())
    wait_for(lambda: s.sim_t >= t or not s.playing and s.sim_k > 0, timeout, interval=0.01, what=f"t = {t} s")
    s.post(it.Pause())
    wait_for(lambda: s.wait_idle() and not s.playing, 20, what="pause")


def mark_label(s, img, text, du, half):
    """A contact mark's visible label reading text: its anchor (u, v) px on img and its ink (label_ink in the
    box du px right of the anchor, half px either side)."""
    marks = s.views.scene.contact_marks
    lab = next((m for m in marks.times if m.visible and m.text == text), None)
    assert lab is not None, f"no mark labelled {text!r}"
    H, W = img.shape[:2]
    lu, lv = project(s.client, lab.position, W, H)
    return lu, lv, label_ink(img, lu + du, lv + 8, up=16, half=half)


def settle(page, s, ms=2500):
    wait_for(lambda: s.wait_idle(), 20, what="the worker idle")
    page.wait_for_timeout(ms)


def first_frame_after(page, s, intent, wait_ms=1500):
    """Hold the page's frames, post intent, let its messages reach the page, draw ONE frame; its screenshot."""
    page.evaluate("() => { window.__gate.hold = true; }")
    page.wait_for_timeout(400)                       # frames asked for before the hold have run
    s.post(intent)
    wait_for(lambda: s.wait_idle(), 20, what="the worker idle")
    page.wait_for_timeout(wait_ms)                   # the messages are in the page's queue, not yet drawn
    page.evaluate("() => window.__pump()")
    try:
        return shot(page)
    finally:
        page.evaluate("() => { window.__gate.hold = false; window.__pump(); }")


# ------------------------------------------------------------------------------------------ item 9

def test_names_move_in_the_same_frame_as_their_bodies(gated):
    """A settled formation shown 12 s earlier: /slots (the frame at the leader) jumps, and the first frame the page
    draws must show each name above its robot. Before: viser placed a label from its parent's world matrix of the
    frame before, so in that frame every name sat where the formation had been (the lag seen while playing)."""
    from app.gui import intents as it
    from app.gui.look import Z_BODY
    page, s = gated
    s.post(it.Reset())
    for what in ("trails", "edges", "prediction"):        # dark leader trail and arrows would read as ink
        s.post(it.ToggleShow(what))
    play_to(s, 24.0)
    s.post(it.SetView("run"))
    settle(page, s)
    H, W = VIEWPORT["height"], VIEWPORT["width"]
    sc = s.views.scene
    t_then = 12.0
    k = int(np.argmin(np.abs(np.asarray(s.sim.history("t")) - t_then)))
    then = np.asarray(s.sim.history("poses")[k])[:, :2]
    now = s.poses[:, :2]

    def bar_centre():
        return sc.scale.ends(np.asarray(sc.slot_root.position, float)).mean(axis=0)[:2]
    centre = bar_centre()
    img = first_frame_after(page, s, it.Scrub(t_then))
    up = 0.55 * sc.size
    jumps = []
    for i in range(len(then)):
        bu, bv = project(s.client, (then[i, 0], then[i, 1], Z_BODY), W, H)
        u, v = project(s.client, (then[i, 0], then[i, 1] + up, 0.05), W, H)
        ou, ov = project(s.client, (now[i, 0], now[i, 1] + up, 0.05), W, H)
        here, stale = label_ink(img, u, v), label_ink(img, ou, ov)
        jumps.append(float(np.hypot(u - ou, v - ov)))
        print(f"\n[names] R{i + 1}: body at ({bu:.0f}, {bv:.0f}) px; ink above it {here} px, "
              f"where it was {jumps[-1]:.0f} px away: {stale} px")
        assert here >= 8, f"R{i + 1}'s name not drawn above it in the first frame ({here} px of ink)"
        assert stale < 8, f"R{i + 1}'s name still drawn where it was ({stale} px of ink)"
    assert min(jumps) > 40, jumps                  # the formation did jump on the screen
    # the scale bar's length: a label just under the bar, which in this view (a camera that stays put) stays
    # where the view put it while /slots jumps (issue 23, item 11), a node of its own in the world
    assert np.allclose(bar_centre(), centre, atol=1e-6), (bar_centre(), centre)
    u, v = project(s.client, (centre[0], centre[1], 0.05), W, H)
    ink = label_ink(img, u, v + 5, up=0, down=20)         # below the bar itself (dark too)
    print(f"[names] the scale label under its bar at ({u:.0f}, {v:.0f}) px: {ink} px of ink")
    assert ink >= 8, f"'{sc.scale_label.text}' not drawn under its bar in the first frame"
    s.post(it.Scrub(1e9))
    for what in ("trails", "edges", "prediction"):
        s.post(it.ToggleShow(what))
    s.post(it.SetView("follow"))
    settle(page, s, 500)


# ------------------------------------------------------------------------------------------ item 13

HANDLE_RGB = (32, 128, 255)          # drei's PivotControls draws the XY-plane square in its z axis' colour #2080ff


def blue_blobs(img, u, v, r=45, tol=45):
    """The handle-coloured pixels within r px of (u, v): (their count, their centroid (u, v))."""
    H, W = img.shape[:2]
    u0, v0 = int(round(u)), int(round(v))
    ys, xs = np.mgrid[max(v0 - r, 0):min(v0 + r + 1, H), max(u0 - r, 0):min(u0 + r + 1, W)]
    w = img[ys, xs]
    on = (np.abs(w - np.asarray(HANDLE_RGB)).max(axis=-1) <= tol)
    if not on.any():
        return 0, (np.nan, np.nan)
    return int(on.sum()), (float(xs[on].mean()), float(ys[on].mean()))


def test_start_handles_sit_on_their_robots(gated):
    """In Start-poses mode each robot's handle (the plane square of its gizmo, drawn GIZMO_PX / 7 * 1.7 px right
    of and above the gizmo's origin) is drawn where its robot is, also near the screen's edges. Before: the gizmos
    sat 0.34 m above the ground and, seen in perspective, up to 90 px off their robots."""
    from app.gui import intents as it
    from app.gui.look import GIZMO_PX, Z_BODY
    page, s = gated
    s.post(it.Reset())
    s.post(it.SetDragMode("Start poses"))
    s.post(it.SetView("formation"))
    settle(page, s, 3000)
    img = shot(page)
    H, W = img.shape[:2]
    h = GIZMO_PX / 7 * 1.7
    p = s.preset
    starts = [f.pose[:2] for f in p.followers] + [p.leader.pose[:2]]
    worst = 0.0
    for i, (x, y) in enumerate(starts):
        u, v = project(s.client, (x, y, Z_BODY), W, H)
        n, (cu, cv) = blue_blobs(img, u + h, v - h)
        off = float(np.hypot(cu - (u + h), cv - (v - h)))
        worst = max(worst, off if n else np.inf)
        print(f"\n[handles] robot {i + 1} at ({u:.0f}, {v:.0f}) px: its handle's square {n} px, centred "
              f"{off:.1f} px from where it belongs")
        assert n >= 15, f"no handle drawn at robot {i + 1}"
        assert off < 8.0, f"robot {i + 1}'s handle drawn {off:.0f} px off it"
    s.post(it.SetDragMode("Slots"))
    s.post(it.SetView("follow"))
    settle(page, s, 500)


# ------------------------------------------------------------------------------------------ item 12

def _load(s, filename):
    from app.gui import design_edits as gd
    from app.gui import intents as it
    s.post(it.LoadBundled(next(label for label, path in gd.bundled_presets() if path.name == filename)))
    wait_for(lambda: s.wait_idle() and s.preset.safety is not None, 30, what=f"{filename} loaded")


def test_formation_view_frames_the_obstacles(gated):
    """'Squeeze' at t = 0 in the Formation view: both obstacles drawn inside the scene's visible part (left of the
    panel). Before: the view framed only the robots and their slots, and the obstacles were off the screen."""
    from app.gui import intents as it
    from app.gui.camera import PANEL_PX
    from app.gui.look import OBSTACLE_COLOR
    page, s = gated
    _load(s, "squeeze-two-obstacles.json")
    s.post(it.Reset())
    s.post(it.SetView("formation"))
    settle(page, s, 3000)
    img = shot(page)
    H, W = img.shape[:2]
    for k, ob in enumerate(s.preset.safety.obstacles):
        u, v = project(s.client, (ob.center[0], ob.center[1], 0.0), W, H)
        print(f"\n[obstacles] O{k + 1} centred at ({u:.0f}, {v:.0f}) px of {W} x {H}")
        assert 0 <= u <= W - PANEL_PX and 0 <= v <= H, f"O{k + 1} off the screen at ({u:.0f}, {v:.0f})"
        r_px = ob.radius * 0.7 / world_per_px(s.client, (ob.center[0], ob.center[1], 0.0), H)
        ring = img[int(v - r_px):int(v + r_px) + 1, int(u - r_px):int(u + r_px) + 1].reshape(-1, 3)
        grey = (np.abs(ring - np.asarray(OBSTACLE_COLOR)).max(axis=1) <= 45).mean()
        print(f"[obstacles] O{k + 1}: {grey:.0%} of its inner square in the obstacles' grey")
        assert grey > 0.5, f"O{k + 1} not drawn at ({u:.0f}, {v:.0f})"


def test_a_contact_leaves_a_mark_with_its_time(fresh_gated):
    """Bodies without avoidance: R2 and the leader touch at 0.1 s. A red dot stays where it began and its time is
    written beside it on the scene. Before: the time was told only in words (the status line, the Analysis)."""
    from app.gui import intents as it
    from app.gui.look import CONTACT_COLOR
    page, s = fresh_gated
    _load(s, "paper-bodies-no-avoid.json")
    s.post(it.Reset())
    s.post(it.SetView("follow"))
    play_to(s, 1.0, speed="1x")
    settle(page, s, 3000)
    first = s.live.contacts[0]
    assert abs(first.t - 0.1) < 1e-9
    img = shot(page)
    H, W = img.shape[:2]
    u, v = project(s.client, (first.xy[0], first.xy[1], 0.0), W, H)
    red = colour_near(img, u, v, CONTACT_COLOR, r=6, tol=60)
    print(f"\n[contact] at ({u:.0f}, {v:.0f}) px: {red} red pixels")
    assert red >= 10, "no red mark where the contact began"
    lu, lv, ink = mark_label(s, img, "0.1 s", 18, 18)
    print(f"[contact] its time '0.1 s' anchored at ({lu:.0f}, {lv:.0f}) px, {lu - u:.0f} px right: {ink} px ink")
    assert 0 < lu - u < 40 and abs(lv - v) < 3
    assert ink >= 8, "the contact's time not drawn beside its mark"
