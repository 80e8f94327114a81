"""Issue 23 item 15 at a projector's 1600 x 900, in headless Chromium: a hover hint never covers the status line
(the boxes of the hint as drawn and of the status line do not intersect), and the graph's ●/○ toggles and the
time slider's end labels are readable, each measured on its own (>= 14 px by default, >= 16 px presenting).
"""
from __future__ import annotations

import pytest
from browser_util import goto_tab, open_page, row, wait_for

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")

# The status line's box (the markdown block whose first paragraph reads "t = ... s / ..."), CSS px
STATUS_BOX_JS = r"""() => { const p = [...document.querySelectorAll('p')].find(p => /^t = -?[0-9.]+ s \//.test(
    p.textContent.trim()) && p.offsetParent !== null);
  if (!p) return null;
  const r = p.parentElement.getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; }"""
# The hints drawn now: [text, box] of every tooltip that is shown (fully opaque, laid out)
HINTS_JS = """() => [...document.querySelectorAll('.mantine-Tooltip-tooltip')]
  .filter(e => getComputedStyle(e).opacity === '1' && e.getBoundingClientRect().width > 0)
  .map(e => { const r = e.getBoundingClientRect(); return [e.textContent, [r.left, r.top, r.width, r.height]]; })"""
# [text, font size px] of each piece of text of the kind: the slider's end labels, the graph's toggles
SIZES_JS = r"""(kind) => {
  const els = kind === 'slider' ? [...document.querySelectorAll('.mantine-Slider-markLabel')]
            : [...document.querySelectorAll('button .mantine-Button-label')]
                .filter(e => /^[●○·][0-9]+$/.test(e.textContent.trim()));
  return els.filter(e => e.offsetParent !== null && e.getBoundingClientRect().height > 0)
            .map(e => [e.textContent.trim(), parseFloat(getComputedStyle(e).fontSize)]); }"""


def _intersect(a, b) -> bool:
    return min(a[0] + a[2], b[0] + b[2]) > max(a[0], b[0]) and min(a[1] + a[3], b[1] + b[3]) > max(a[1], b[1])


@pytest.fixture(scope="module")
def projector(browser, designer):
    page, s = open_page(browser, designer, timeout=180.0, viewport={"width": 1600, "height": 900})
    yield page, s
    page.context.close()


def _hover_hint(page, locator, hint: str):
    """Hover the control until its hint is drawn; (hint box, status box)."""
    def shown():
        page.mouse.move(700, 450)
        page.wait_for_timeout(300)
        box = locator.bounding_box()
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2, steps=8)   # (a jump: no hint)
        for _ in range(10):                  # Mantine's delay and fade, slow on a starved machine
            page.wait_for_timeout(400)
            if found := [b for t, b in page.evaluate(HINTS_JS) if t.startswith(hint[:30])]:
                return found
        return None
    boxes = wait_for(shown, 90, interval=0.2, what=f"the hint '{hint[:30]}...'")
    status = page.evaluate(STATUS_BOX_JS)
    page.mouse.move(700, 450)
    return boxes[0], status


def _check_hints(page, s, where: str) -> None:
    run = s.views.panels.run
    for handle in (run.speed, run.time):      # the controls just below the status line
        loc = page.locator(f"[id='{handle._impl.uuid}']")
        hint, status = _hover_hint(page, loc, handle.hint)
        print(f"\n[hints] {where}: '{handle.label}' hint at {[round(x) for x in hint]}, status line at "
              f"{[round(x) for x in status]}")
        assert status is not None and status[2] > 100, status
        assert hint[0] >= 0 and hint[0] + hint[2] <= 1600 and hint[1] >= 0 and hint[1] + hint[3] <= 900, hint
        assert not _intersect(hint, status), (handle.label, hint, status)


def test_hints_never_cover_the_status_line(projector):
    """Hovering Speed and the time slider (the controls just below the status line) draws their hints, wholly on
    screen and apart from the status line, by default and in presentation mode with the wide plots view (a
    wider main panel docked right). Before: the hints opened above the controls, over the status line."""
    page, s = projector
    goto_tab(page, "Design")
    _check_hints(page, s, "default")
    row(page, "Presentation mode").locator("input[type=checkbox]").dispatch_event("click")
    wait_for(lambda: s.wait_idle() and s.view.presentation, 20, what="presentation mode on")
    row(page, "Plots beside the scene").locator("input[type=checkbox]").dispatch_event("click")
    wait_for(lambda: s.wait_idle() and s.view.wide_plots, 20, what="the wide plots view on")
    page.wait_for_timeout(1500)
    _check_hints(page, s, "presenting, wide")
    _back_to_default(s)


def _back_to_default(s) -> None:
    from app.gui import intents as it
    s.post(it.SetWidePlots(False))
    s.post(it.SetPresentation(False))
    wait_for(lambda: s.wait_idle() and not s.view.wide_plots and not s.view.presentation, 30, what="the default view")


def _sizes(page, kind: str, tab: str):
    goto_tab(page, tab)
    return wait_for(lambda: page.evaluate(SIZES_JS, kind), 20, what=f"the {kind} labels laid out")


def test_graph_toggles_and_slider_end_labels_are_readable(projector):
    """The ●/○ toggles of A and B and the time slider's two end labels, each kind on its own: >= 14 px by
    default, >= 16 px in presentation mode (before: 11 px toggles, 8.9 px slider labels)."""
    page, s = projector
    M = len(s.preset.followers)
    for limit in (14.0, 16.0):
        if limit == 16.0:
            from app.gui import intents as it
            s.post(it.SetPresentation(True))
            wait_for(lambda: s.wait_idle() and s.view.presentation, 20, what="presentation mode on")
            page.wait_for_timeout(1000)
        toggles = _sizes(page, "toggles", "Graph")
        ends = _sizes(page, "slider", "Design")
        print(f"\n[sizes] limit {limit:g}: toggles {sorted({f for _, f in toggles})} px ({len(toggles)}), "
              f"slider ends {ends}")
        assert len(toggles) >= M * M, len(toggles)            # every entry of A's rows, then B's
        assert min(f for _, f in toggles) >= limit, toggles
        assert [t for t, _ in ends][:2] == ["0", f"{s.preset.duration:g}"], ends
        assert min(f for _, f in ends) >= limit, ends
    _back_to_default(s)
