"""The page's layout at a projector's 1600 x 900 (issue 23, items 10, 15, 16, 18), measured in headless Chromium:
bounding boxes, computed font sizes and the charts' own pixels, never an element's mere presence.
"""
from __future__ import annotations

import numpy as np
import pytest
from browser_util import colour_near, open_page, row, shot, wait_for
from test_browser_truth import PALETTE, SMALL_TEXT_JS, chart_pixels

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")

# Boxes (CSS px: left, top, width, height) of what the layout is made of: the scene's 3D canvas (the largest
# canvas outside the charts), each uPlot chart's canvas with its title, the main panel's tabs and the run's buttons.
BOXES_JS = """() => {
  const box = e => { const r = e.getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; };
  const scene = [...document.querySelectorAll('canvas')].filter(c => !c.closest('.uplot'))
      .sort((a, b) => b.width * b.height - a.width * a.height)[0];
  const charts = [...document.querySelectorAll('.uplot')].filter(u => u.offsetParent !== null)
      .map(u => [u.querySelector('.u-title')?.textContent || '', box(u.querySelector('canvas'))]);
  const tabs = [...document.querySelectorAll('[role=tab]:not([title^="Plots at a glance"])')]
      .filter(t => t.offsetParent !== null).map(box);
  const run = [...document.querySelectorAll('button')].filter(b => ['Play', 'Pause', 'Step', 'Reset']
      .includes(b.innerText.trim()) && b.offsetParent !== null).map(b => [b.innerText.trim(), box(b)]);
  return {scene: box(scene), charts, tabs, run, W: innerWidth, H: innerHeight};
}"""
GLANCE_TITLES = ("e1: heading consensus error", "e2, z2 component", "e2, z3 component", "Shape error")


def _overlap(a, b) -> float:
    """The area two boxes (left, top, width, height) share, px^2."""
    w = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
    h = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
    return max(w, 0.0) * max(h, 0.0)


def _tick(page, label):
    row(page, label).locator("input[type=checkbox]").dispatch_event("click")


@pytest.fixture(scope="module")
def projector(browser, designer):
    """A page at a projector's 1600 x 900 (generous waits: the page loads slowly on a starved machine)."""
    page, s = open_page(browser, designer, timeout=180.0, viewport={"width": 1600, "height": 900})
    yield page, s
    page.context.close()


def test_lecture_shows_the_scene_and_four_plots_at_once(projector):
    """Item 10 (the issue's Done-when): at 1600 x 900 in presentation mode with 'Plots beside the scene', four
    charts are wholly on screen, apart from each other and from the scene's middle, each drawing its curve
    with finite data; the robots are drawn in the scene; no text under 16 px; the tabs in at most two rows
    and Play ... Reset in one. Before: one chart at a time in a 400 px panel, 9 tabs in three rows, Reset
    under Play."""
    from app.gui.look import Z_BODY
    page, s = projector
    _tick(page, "Presentation mode")
    wait_for(lambda: s.wait_idle() and s.view.presentation, 20, what="presentation mode on")
    _tick(page, "Plots beside the scene")
    wait_for(lambda: s.wait_idle() and s.view.wide_plots, 20, what="the wide plots view on")
    from app.gui import intents as it
    s.post(it.SetSpeed("4x"))
    s.post(it.Play())                   # (a click's wait for the page's navigations outlasts a starved machine)
    wait_for(lambda: s.sim_t >= 8.0, 120, what="t = 8 s")
    s.post(it.Pause())
    wide = s.views.panels.wide.plots
    wait_for(lambda: s.wait_idle() and len(wide.plots["e1"].data[0]) > 20, 30, what="the four plots' data")
    page.wait_for_timeout(2500)
    def laid_out():
        b = page.evaluate(BOXES_JS)
        glance = [(t, bx) for t, bx in b["charts"] if any(t.startswith(g) for g in GLANCE_TITLES) and bx[2] > 0]
        return len(glance) == 4 and (b, glance)
    try:
        b, glance = wait_for(laid_out, 60, what="four charts drawn")
    except AssertionError:
        print(f"\n[wide] charts laid out: {page.evaluate(BOXES_JS)['charts']}")
        raise
    W, H = b["W"], b["H"]
    print(f"\n[wide] scene {np.round(b['scene'])}; charts {[(t[:12], np.round(bx).tolist()) for t, bx in glance]}")
    sc = b["scene"]
    middle = (sc[0] + sc[2] / 4, sc[1] + sc[3] / 4, sc[2] / 2, sc[3] / 2)      # the scene's central area
    assert sc[2] >= 500 and sc[3] >= 800, sc                                  # the scene is not lost
    for i, (t, bx) in enumerate(glance):
        assert bx[0] >= 0 and bx[1] >= 0 and bx[0] + bx[2] <= W and bx[1] + bx[3] <= H, (t, bx)   # wholly on screen
        assert bx[2] >= 300 and bx[3] >= 100, (t, bx)                                              # readable
        assert _overlap(bx, middle) == 0, (t, bx, middle)
        for t2, bx2 in glance[i + 1:]:
            assert _overlap(bx, bx2) == 0, (t, t2)
    # the main panel: tabs in at most two rows, the run's four buttons in one
    rows = sorted({round(t[1]) for t in b["tabs"]})
    tops = {name: round(bx[1]) for name, bx in b["run"]}
    print(f"[wide] tab rows at {rows}; run buttons at {tops}")
    assert 1 <= len(rows) <= 2, rows
    assert len(tops) == 4 and len(set(tops.values())) == 1, tops
    # what each chart draws: finite data for every series shown, its curve's colour across the chart
    for key, title in zip(("e1", "e2a", "e2b", "shape"), GLANCE_TITLES, strict=True):
        h = wide.plots[key]
        hidden = {i + 1 for i in wide._empty[key]}
        for j, c in enumerate(h.data):
            assert j in hidden or np.isfinite(np.asarray(c, float)).all(), (key, j)
        colours = [(30, 30, 30)] if key == "shape" else PALETTE
        hits = [r[2] for rgb in colours if (r := chart_pixels(page, title, rgb, 30)) is not None]
        w = chart_pixels(page, title, colours[0], 30)[0]
        xs = np.concatenate([hh[:, 0] for hh in hits]) if hits else np.zeros(0)
        span = float(np.ptp(xs)) / w if len(xs) else 0.0
        print(f"[wide] {key}: {len(xs)} curve pixels across {span:.0%} of the width")
        assert span > 0.85, (key, span)
    # the scene still shows the formation: each robot's colour where it is projected in the scene's canvas
    img = shot(page)
    from browser_util import project
    for i, (x, y, _) in enumerate(s.poses):
        u, v = project(s.client, (x, y, Z_BODY + 0.1 * s.views.scene.size), sc[2], sc[3])
        u, v = u + sc[0], v + sc[1]
        n = colour_near(img, u, v, PALETTE[i], r=12, tol=50) if sc[0] <= u < sc[0] + sc[2] and 0 <= v < H else 0
        assert n >= 3, f"R{i + 1} not drawn at ({u:.0f}, {v:.0f})"
    small = page.evaluate(SMALL_TEXT_JS, 16.0)
    print(f"[wide] text under 16 px: {small[:8]}")
    assert not small, small[:12]


# The box of the editor (input) in the row labelled label, or None when it is not laid out (a closed folder).
EDITOR_BOX_JS = """(label) => {
  const l = [...document.querySelectorAll('label')].find(e => e.textContent.trim() === label);
  const row = l && l.closest('.mantine-Flex-root');
  const inp = row && row.querySelector('input');
  if (!inp) return null;
  const r = inp.getBoundingClientRect();
  return r.width > 0 && r.height > 0 && inp.offsetParent !== null ? [r.left, r.top, r.width, r.height] : null;
}"""


def test_the_papers_lesson_controls_are_not_in_closed_folders(projector):
    """Item 18: Scheme, Avoid contacts and the network's loss are laid out when the Parameters tab opens (before:
    each sat in a closed folder, Coordination, Bodies and Network)."""
    from browser_util import goto_tab
    page, s = projector
    goto_tab(page, "Parameters")
    for label in ("Scheme", "Avoid contacts", "Loss: fraction of messages lost", "Delay (periods)"):
        box = wait_for(lambda label=label: page.evaluate(EDITOR_BOX_JS, label), 20, what=f"'{label}' laid out")
        print(f"\n[folders] {label}: {np.round(box).tolist()}")
        assert box[2] >= 12 and box[3] >= 12, (label, box)       # a checkbox is 15 px square
    goto_tab(page, "Design")
