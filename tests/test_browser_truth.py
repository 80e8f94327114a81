"""What the page draws is what the run says (issue 23), in real headless Chromium: the stability chart's curve,
the robots while the time slider shows the past, the plots' line at the shown time, the ghost against the
design's prediction, the peaks of a thinned plot, the unreachable followers' rings.

Each test looks at pixels: a uPlot chart's own 2D canvas (getImageData), or a screenshot of the 3D scene
kept in memory (never written to the repository). The server-side session gives where things must be.
One page (the module's ``tab``) in test order.
"""
from __future__ import annotations

import re

import numpy as np
import pytest
from browser_util import click_run, colour_near, goto_tab, label_ink, project, reset, row, shot, wait_for, world_per_px

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")

# The pixels of a uPlot chart (found by its title) within tol of rgb on every channel, in CSS px relative to
# the plotting area (.u-over), and that area's size. uPlot draws its series on one 2D canvas per chart.
CHART_PIXELS_JS = """([title, rgb, tol]) => {
  const u = [...document.querySelectorAll('.uplot')].find(
      e => (e.querySelector('.u-title')?.textContent || '').includes(title) && e.offsetParent !== null);
  if (!u) return null;
  const c = u.querySelector('canvas'), over = u.querySelector('.u-over');
  const cr = c.getBoundingClientRect(), orr = over.getBoundingClientRect();
  if (!cr.width || !orr.width) return null;
  const sx = c.width / cr.width, sy = c.height / cr.height;
  const x0 = Math.round((orr.left - cr.left) * sx), y0 = Math.round((orr.top - cr.top) * sy);
  const w = Math.round(orr.width * sx), h = Math.round(orr.height * sy);
  const d = c.getContext('2d').getImageData(x0, y0, w, h).data;
  const hits = [];
  for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) {
    const k = 4 * (y * w + x);
    if (d[k + 3] > 128 && Math.abs(d[k] - rgb[0]) <= tol && Math.abs(d[k + 1] - rgb[1]) <= tol
        && Math.abs(d[k + 2] - rgb[2]) <= tol) hits.push([x / sx, y / sy]);
  }
  return {w: orr.width, h: orr.height, hits: hits};
}"""


def chart_pixels(page, title, rgb, tol=30):
    """(width, height, hits (n, 2) [x, y] CSS px in the plotting area) of the chart titled title, or None."""
    r = page.evaluate(CHART_PIXELS_JS, [title, list(rgb), tol])
    if r is None:
        return None
    return r["w"], r["h"], np.asarray(r["hits"], float).reshape(-1, 2)






def finite_columns(handle) -> bool:
    return all(np.isfinite(np.asarray(c, float)).all() for c in handle.data)


def play_to(page, s, t, speed="max", timeout=120):
    """Play at speed until the run's time reaches t s (or it ends), then pause."""
    from app.gui import intents as it
    s.post(it.SetSpeed(speed))
    s.wait_idle()
    click_run(page, "Play")
    wait_for(lambda: s.sim_t >= t or not s.playing and s.sim_k > 0, timeout, interval=0.01, what=f"t = {t} s")
    s.post(it.Pause())
    wait_for(lambda: s.wait_idle() and not s.playing, 20, what="pause")


def wait_prediction(s, timeout=120):
    wait_for(lambda: s.wait_idle() and s.pred_result is not None and s.pred_gen_drawn == s.pred_gen_requested
             and s.pred_result.scenario.R == s.scenario.R, timeout, what="the design's predicted run")


# ------------------------------------------------------------------------------------------ item 1

def test_stability_chart_draws_curve_boundary_and_this_design(tab):
    """Before: the 'this design' series was NaN but for one point (uPlot 1.6 then drew nothing at all)."""
    page, s = tab
    an = s.views.panels.analysis
    wait_prediction(s)
    wait_for(lambda: s.wait_idle() and len(an.stability.data[0]) > 10, 60, what="the stability curve's data")
    assert finite_columns(an.stability), "a NaN in the stability chart's data"
    goto_tab(page, "Analysis")
    title = "spectral radius against R"
    page.locator(".uplot", has_text=title).first.scroll_into_view_if_needed()
    rgb = {"spectral radius": (31, 119, 180), "1: stability boundary": (220, 20, 30), "this design's R": (30, 30, 30)}
    curve = wait_for(lambda: (r := chart_pixels(page, title, rgb["spectral radius"])) and len(r[2]) > 50 and r, 20,
                     what="the curve's colour in the chart")
    w, h, hits = curve
    span = np.ptp(hits[:, 0]) / w
    print(f"\n[stability] curve pixels {len(hits)}, across {span:.0%} of the width")
    assert span > 0.9, span                              # drawn from R = 1 to 1e5
    _, _, red = chart_pixels(page, title, rgb["1: stability boundary"])
    assert len(red) > 30 and np.ptp(red[:, 0]) / w > 0.8, len(red)
    # this design's R: a vertical line where log R falls on the axis from 1 to 1e5
    _, _, dark = chart_pixels(page, title, rgb["this design's R"], tol=25)
    x_R = np.log10(s.scenario.R) / 5 * w
    col = dark[np.abs(dark[:, 0] - x_R) <= 4]
    print(f"[stability] this design's line: {len(col)} pixels at x = {x_R:.0f} of {w:.0f}")
    assert len(col) and np.ptp(col[:, 1]) > 0.8 * h, (len(col), x_R)
    goto_tab(page, "Design")


# ------------------------------------------------------------------------------------------ item 2 (+ 19, 7)

STATUS_JS = r"""() => { const p = [...document.querySelectorAll('p')].find(
                          p => /^t = -?[0-9.]+ s \//.test(p.textContent.trim()));
                        return p ? p.parentElement.innerHTML : null; }"""
PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75))


def vertical_line(page, title, rgb, x_frac, tol=30):
    """The pixels of rgb within 4 px of x_frac of the chart's width: (how many, their vertical extent / height)."""
    w, h, hits = wait_for(lambda: chart_pixels(page, title, rgb, tol), 20, what=f"the chart '{title}'")
    col = hits[np.abs(hits[:, 0] - x_frac * w) <= 4]
    return len(col), (float(np.ptp(col[:, 1])) / h if len(col) else 0.0)


def test_scrubbing_in_follow_view_shows_the_robots_then(tab):
    """Before: the camera followed the leader of now while the robots were drawn where they were then:
    typing 3 s into the Time box left only trails and the grid on screen. The plots had no line at 3 s."""
    from app.gui.look import Z_BODY
    page, s = tab
    reset(page, s)
    assert s.view.follow                                       # the page's default view
    play_to(page, s, 12.0, speed="4x")
    t_end = s.sim_t
    box = row(page, "Time (s)").locator("input.mantine-NumberInput-input")
    box.fill("3")
    box.press("Enter")
    wait_for(lambda: s.wait_idle() and s.view.scrub_t is not None and abs(s.view.scrub_t - 3.0) < 0.06, 20,
             what="the slider at 3 s")
    k, t = s.live.at(3.0)
    P = s.sim.history("poses")[k]
    sz = s.views.scene.size
    # the scene's own state: the bodies at the poses of t = 3 s
    wait_for(lambda: np.abs(s.views.scene.drawn_xy()[:-1] - P[:, :2]).max() <= 0.03 * sz + 1e-6, 20,
             what="the bodies at the scrubbed poses")
    page.wait_for_timeout(2500)                                # the camera's echo and a few frames
    img = shot(page)
    H, W = img.shape[:2]
    for i, (x, y, _) in enumerate(P):
        u, v = project(s.client, (x, y, Z_BODY + 0.1 * sz), W, H)
        n = colour_near(img, u, v, PALETTE[i], r=12, tol=50) if 0 <= u < W and 0 <= v < H else 0
        print(f"\n[scrub] R{i + 1} at ({u:.0f}, {v:.0f}) px: {n} pixels of its colour")
        assert n >= 3, f"R{i + 1} not drawn at ({u:.0f}, {v:.0f}) of {W} x {H} at t = {t} s"
    # the status says so in bold, without raw markdown (item 7)
    html = wait_for(lambda: (h := page.evaluate(STATUS_JS)) and "Showing t = 3.0 s" in h and h, 20,
                    what="'Showing t = 3.0 s' in the status")
    assert "**" not in html and "<strong>Showing t = 3.0 s" in html, html
    # the plots: a line at the shown time (item 19)
    e1 = s.views.panels.plots.plots["e1"]
    wait_for(lambda: s.wait_idle() and np.isclose(np.asarray(e1.data[0])[np.argmax(e1.data[-1])], t, atol=1e-4),
             20, what="the plots' line at the shown time")
    goto_tab(page, "Plots")
    n, extent = wait_for(lambda: (r := vertical_line(page, "e1: heading consensus error", (150, 40, 200),
                                                     t / t_end)) and r[1] > 0.8 and r, 20,
                         what="the shown-time line in the e1 chart")
    print(f"[scrub] the e1 chart's line at {t / t_end:.0%} of its width: {n} pixels over {extent:.0%} of its height")
    goto_tab(page, "Design")
    reset(page, s)


# ------------------------------------------------------------------------------------------ item 3

def test_ghost_is_compared_with_the_new_designs_prediction(tab):
    """Before: after "Keep as ghost" and a change of R (10 to 1e4), the plots showed the ghost against the live
    record of the old run: the two traces lay on top of each other. Now this design's predicted run is drawn
    too."""
    from app.gui import intents as it
    page, s = tab
    reset(page, s)
    wait_prediction(s)
    s.post(it.KeepGhost())
    wait_for(lambda: s.wait_idle() and s.ghost is not None, 20, what="the ghost kept")
    s.post(it.SetParam("mpc.R", "10000"))
    wait_for(lambda: s.wait_idle() and s.scenario.R == 10000.0, 20, what="R = 1e4")
    wait_prediction(s)
    play_to(page, s, 12.0, speed="4x")
    title = "Largest consensus error"
    h = s.views.panels.plots.plots["largest"]
    wait_for(lambda: s.wait_idle() and len(h.data) == 5 and np.isfinite(np.asarray(h.data[2])).all(), 20,
             what="the predicted run in the plot's data")
    t, now, pred, ghost = (np.asarray(c, float) for c in h.data[:4])
    assert np.isfinite(ghost).all()
    diff = float(np.abs(pred - ghost).max() / np.abs(ghost).max())
    print(f"\n[ghost] largest |prediction - ghost| / max |ghost| = {diff:.2f}")
    assert diff > 0.1, diff
    goto_tab(page, "Plots")
    page.locator(".uplot", has_text=title).first.scroll_into_view_if_needed()
    w, hh, blue = wait_for(lambda: (r := chart_pixels(page, title, (31, 119, 180), 25)) and len(r[2]) > 30 and r,
                           20, what="the prediction's colour in the chart")
    _, _, grey = chart_pixels(page, title, (160, 160, 160), 12)
    assert len(grey) > 20, len(grey)
    cols = sorted(set(np.round(blue[:, 0]).astype(int)) & set(np.round(grey[:, 0]).astype(int)))
    gap = [abs(np.median(blue[np.round(blue[:, 0]) == c, 1]) - np.median(grey[np.round(grey[:, 0]) == c, 1]))
           for c in cols]
    print(f"[ghost] prediction {len(blue)} px, ghost {len(grey)} px; apart by up to {max(gap, default=0):.0f} px")
    assert max(gap, default=0) > 4, "the prediction and the ghost are drawn on top of each other"
    goto_tab(page, "Design")
    s.post(it.ClearGhost())
    s.post(it.SetParam("mpc.R", "10"))
    wait_for(lambda: s.wait_idle() and s.scenario.R == 10.0 and s.ghost is None, 20, what="back to R = 10")


# ------------------------------------------------------------------------------------------ item 4

LEGEND_JS = """(title) => {
  const u = [...document.querySelectorAll('.uplot')].find(
      e => (e.querySelector('.u-title')?.textContent || '').includes(title));
  return [...u.querySelectorAll('.u-legend .u-series')].map(r => r.innerText.replace(/\\s+/g, ' ').trim());
}"""
CURSOR_PTS_JS = """(title) => {
  const u = [...document.querySelectorAll('.uplot')].find(
      e => (e.querySelector('.u-title')?.textContent || '').includes(title));
  const o = u.querySelector('.u-over').getBoundingClientRect();
  return [...u.querySelectorAll('.u-cursor-pt')].map(p => { const r = p.getBoundingClientRect();
    return [r.left + r.width / 2 - o.left, r.top + r.height / 2 - o.top]; });
}"""


def test_peak_drawn_as_recorded(tab):
    """e1's transient minimum is R4's -0.847 mrad at t = 0.1 s (the run's CSV). Before, the plot took every
    1.5th sample of the 301 and drew the spike through t = 0.2 s: -0.48 mrad."""
    from app.outputs import files as outputs
    page, s = tab
    reset(page, s)
    play_to(page, s, 60.0, speed="max")                         # the whole 30 s: 301 samples, more than drawn
    assert s.sim.done
    rows = [r.split(",") for r in outputs.trajectory_csv(s.live.sim.result()).splitlines()]
    col = rows[0].index("e1")
    e1 = np.array([[float(r[0]), float(r[1][1:]) if r[1][0] == "R" else np.nan, float(r[col])] for r in rows[1:]
                   if r[1].startswith("R")])
    i = int(np.argmin(e1[:, 2]))
    t_min, robot, low = e1[i]
    print(f"\n[peak] the CSV's e1 minimum: R{robot:.0f} {low * 1e3:.3f} mrad at t = {t_min:.1f} s")
    assert abs(low * 1e3 + 0.847) < 5e-4 and abs(t_min - 0.1) < 1e-9
    h = s.views.panels.plots.plots["e1"]
    title = "e1: heading consensus error"
    wait_for(lambda: s.wait_idle() and "(mrad)" in h.title, 20, what="e1 in mrad")
    data = [np.asarray(c, float) for c in h.data]
    assert len(data[0]) <= 400
    drawn = data[int(robot)]
    assert abs(drawn.min() - low * 1e3) < 1e-4, (drawn.min(), low * 1e3)       # the data sent: float32 mrad
    goto_tab(page, "Plots")
    chart = page.locator(".uplot", has_text=title).first
    chart.scroll_into_view_if_needed()
    over = chart.locator(".u-over").bounding_box()
    # zoom into the first second (a drag across the chart selects x), then hover t = 0.1 s
    x_of = lambda tt: over["x"] + tt / s.sim_t * over["width"]          # noqa: E731
    ymid = over["y"] + over["height"] / 2
    page.mouse.move(x_of(0.0) + 0.5, ymid)
    page.mouse.down()
    page.mouse.move(x_of(1.0), ymid, steps=5)
    page.mouse.up()
    page.wait_for_timeout(500)
    page.mouse.move(over["x"] + 0.1 * over["width"], ymid)             # t = 0.1 s of [0, 1] s
    page.wait_for_timeout(500)
    legend = page.evaluate(LEGEND_JS, title)
    print(f"[peak] legend at t = 0.1 s: {legend}")
    assert any(re.fullmatch(r"t \(s\)\s*0\.1", e) for e in legend), legend
    r4 = next(m for e in legend if (m := re.fullmatch(rf"R{robot:.0f}\s*(-?[0-9.]+)", e)))
    assert abs(float(r4.group(1)) - low * 1e3) < 1e-3, r4.group(0)
    # the drawn curve reaches the value: R4's lowest pixel at its cursor point (within 3 px: a line 2 px wide)
    pts = page.evaluate(CURSOR_PTS_JS, title)
    y_pt = pts[int(robot) - 1][1]
    _, hh, px = chart_pixels(page, title, PALETTE[int(robot) - 1], 30)
    print(f"[peak] R4's cursor point at y = {y_pt:.1f} px; its colour's lowest pixel at {px[:, 1].max():.1f} px")
    assert abs(px[:, 1].max() - y_pt) <= 3.0, (px[:, 1].max(), y_pt)
    page.mouse.move(5, 5)
    goto_tab(page, "Design")
    reset(page, s)


# ------------------------------------------------------------------------------------------ item 8

def test_unreachable_followers_are_ringed_in_red(tab):
    """The legend promises a red ring around a follower the leader cannot reach. Before, the rings were drawn
    where the robots had been when the rings were last shown (after the robots moved: off them, unseen)."""
    from app.gui import intents as it
    from app.gui.look import Z_SLOT
    page, s = tab
    reset(page, s)
    play_to(page, s, 6.0, speed="4x")
    s.post(it.TogglePin(0))                                    # the leader talks to nobody: nobody is reached
    wait_for(lambda: s.wait_idle() and s.views.scene.warn.visible, 30, what="the rings shown")
    page.wait_for_timeout(2000)
    img = shot(page)
    H, W = img.shape[:2]
    ring = 0.55 * 1.7 * s.views.scene.size                     # the ring's outer radius (look.RING_V), m
    yy, xx = np.mgrid[0:H, 0:W]
    red = (img[..., 0] > 170) & (img[..., 1] < 90) & (img[..., 2] < 90)
    for i, (x, y, _) in enumerate(s.poses):
        u, v = project(s.client, (x, y, Z_SLOT), W, H)
        r_px = ring / world_per_px(s.client, (x, y, 0.0), H)
        d = np.hypot(xx - u, yy - v)
        on = red & (d >= 0.6 * r_px) & (d <= 1.15 * r_px)         # the annulus of a ring centred on the robot
        quad = [int((on & (np.sign(xx - u) == sx) & (np.sign(yy - v) == sy)).sum()) for sx in (-1, 1) for sy in (-1, 1)]
        print(f"\n[ring] R{i + 1} at ({u:.0f}, {v:.0f}) px, ring {r_px:.0f} px: red in its quarters {quad}")
        assert min(quad) >= 5, f"no red ring around R{i + 1}: {quad}"
    s.post(it.TogglePin(0))
    wait_for(lambda: s.wait_idle() and not s.views.scene.warn.visible, 30, what="the rings gone")
    reset(page, s)


# ------------------------------------------------------------------------------------------ item 9



def test_labels_sit_on_their_robots_after_a_frame(tab):
    """After a pause and a few frames each name is drawn above its robot (issue 23, item 9: names seen far from
    their robots while playing on a starved machine; viser's client places a label from its parent's world
    matrix of the frame before. This checks the paused page; it passed before too: the lag while playing is
    not reproduced here)."""
    from app.gui.look import Z_BODY
    page, s = tab
    reset(page, s)
    assert s.view.follow
    play_to(page, s, 8.0, speed="4x")
    page.wait_for_timeout(2500)                  # the last frame, and the page's frames after it
    img = shot(page)
    H, W = img.shape[:2]
    sc = s.views.scene
    for i, r in enumerate(sc.robots):
        p = np.asarray(r.label.position, float)              # names are placed in the world (app.gui.labels)
        u, v = project(s.client, p, W, H)
        bu, bv = project(s.client, (*s.poses[i, :2], Z_BODY), W, H)
        ink = label_ink(img, u, v)
        print(f"\n[label] R{i + 1}: body ({bu:.0f}, {bv:.0f}), label anchored at ({u:.0f}, {v:.0f}): {ink} px of ink")
        assert np.hypot(u - bu, v - bv) < 0.8 * sc.size / world_per_px(s.client, p, H)   # placed on its robot
        assert ink >= 8, f"no label drawn above R{i + 1} at ({u:.0f}, {v:.0f})"
    reset(page, s)


# ------------------------------------------------------------------------------------------ items 17 and 10

# Every visible piece of text in the page (an element with text of its own): [font size px, text, class].
SMALL_TEXT_JS = """(limit) => {
  const out = [];
  for (const e of document.querySelectorAll('body *')) {
    if (!e.offsetParent && getComputedStyle(e).position !== 'fixed') continue;
    const own = [...e.childNodes].filter(n => n.nodeType === 3 && n.textContent.trim()).map(n => n.textContent.trim());
    if (!own.length) continue;
    const r = e.getBoundingClientRect();
    if (r.width < 1 || r.height < 1 || r.right < 0 || r.left > innerWidth || r.bottom < 0 || r.top > innerHeight)
      continue;
    const f = parseFloat(getComputedStyle(e).fontSize);
    if (f < limit) out.push([f, own.join(' ').slice(0, 40), String(e.className).slice(0, 60)]);
  }
  return out;
}"""


def _open_projector(browser, designer):
    from browser_util import open_page
    return open_page(browser, designer, viewport={"width": 1600, "height": 900})


def test_text_is_readable_from_the_back_row(browser, designer):
    """At 1600 x 900 no text of the page is under 14 px (before: 12.95 px text, 11 px graph toggles, 8.9 px
    slider labels), and in presentation mode none under 16 px, on every tab."""
    from browser_util import clear_notifications
    page, s = _open_projector(browser, designer)
    try:
        clear_notifications(page)
        for limit in (14.0, 16.0):
            if limit == 16.0:
                goto_tab(page, "Design")
                row(page, "Presentation mode").locator("input[type=checkbox]").click()
                wait_for(lambda: s.wait_idle() and s.view.presentation, 20, what="presentation mode on")
                page.wait_for_timeout(1000)
            small = []
            for name in ("Design", "Graph", "Timeline", "Parameters", "Analysis", "Plots", "Presets", "Share",
                         "Help"):
                goto_tab(page, name)
                page.wait_for_timeout(300)
                small += [(name, *x) for x in page.evaluate(SMALL_TEXT_JS, limit)]
            kinds = sorted({(x[1], x[3], x[0]) for x in small})
            print(f"\n[text] under {limit:g} px: {len(small)} pieces, {kinds[:30]}")
            assert not small, small[:12]
    finally:
        page.context.close()


# ------------------------------------------------------------------------------------------ item 14

def test_keyboard_space_plays_and_pauses_ctrl_z_undoes(tab):
    """Space plays and pauses, Ctrl+Z undoes and Ctrl+Shift+Z redoes, and Help lists the keys (before: no
    keyboard shortcuts)."""
    import json

    from app.gui import intents as it
    page, s = tab
    reset(page, s)
    page.mouse.click(5, 890 if page.viewport_size["height"] > 890 else page.viewport_size["height"] - 5)
    page.keyboard.press("Space")
    wait_for(lambda: s.playing, 20, what="Space to play")
    page.keyboard.press("Space")
    wait_for(lambda: s.wait_idle() and not s.playing, 20, what="Space to pause")
    reset(page, s)
    before = json.loads(s.preset_json())
    s.post(it.SetParam("mpc.R", "20"))
    wait_for(lambda: s.wait_idle() and s.scenario.R == 20.0, 20, what="R = 20")
    page.keyboard.press("Control+z")
    wait_for(lambda: s.wait_idle() and json.loads(s.preset_json()) == before, 20, what="Ctrl+Z to undo")
    page.keyboard.press("Control+Shift+z")
    wait_for(lambda: s.wait_idle() and s.scenario.R == 20.0, 20, what="Ctrl+Shift+Z to redo")
    s.post(it.Undo())
    goto_tab(page, "Help")
    page.get_by_text("Keyboard", exact=True).first.wait_for()
    page.get_by_text("Ctrl+Shift+Z (⌘⇧Z)", exact=False).first.wait_for()
    goto_tab(page, "Design")
