"""The Lesson tab in headless Chromium (issue 26), with the mouse: choose Lemma 1, start it, make its reference
solution's edits with the Graph tab's toggles, and read each check mark and the final 'passed' as the page
draws them; in presentation mode no text of the tab is under 16 px."""
from __future__ import annotations

import pytest
from browser_util import goto_tab, row, wait_for
from test_browser_truth import SMALL_TEXT_JS

from app.lessons.reading import read_lesson

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")

# the text drawn in the tab group: the tab names and the shown tab (the others are not displayed, so innerText
# leaves them out)
SHOWN_TAB_JS = """() => { const tab = document.querySelector('[role=tab]');
                          return tab ? tab.parentElement.parentElement.innerText : ''; }"""


def shown(page) -> str:
    return page.evaluate(SHOWN_TAB_JS)


def drawn(page, text, timeout=60.0):
    """Wait until the shown tab draws text; return all its text."""
    try:
        return wait_for(lambda: (t := shown(page)) and text in t and t, timeout, interval=0.2, what=f"{text!r} drawn")
    except AssertionError as e:
        raise AssertionError(f"{e}; the tab shows: {shown(page)[:2000]!r}") from None


def toggle(page, s, receiver, sender, now):
    """Click, in the Graph tab, the toggle of row R<receiver> for R<sender> (1-based), labelled now ('●' / '○')."""
    goto_tab(page, "Graph")
    before = s.preset_json()
    row(page, f"R{receiver} ←").get_by_role("button", name=f"{now}{sender}", exact=True).click()
    wait_for(lambda: s.wait_idle() and s.preset_json() != before, 30, what=f"R{receiver} <- R{sender} toggled")


def test_lemma_1_with_the_mouse(tab):
    page, s = tab
    lesson = read_lesson("lemma-1")
    goto_tab(page, "Lesson")
    row(page, "Lesson").locator("input").first.click()
    page.get_by_role("option", name=lesson.title, exact=True).click()
    page.get_by_role("button", name="Start lesson").click()
    text = drawn(page, "Step 1 of 2")
    assert lesson.title in text and "✗ Not yet" in text and "spanning" in text
    page.get_by_role("button", name="Hint (2 left)").click()
    assert lesson.steps[0].hints[0] in drawn(page, "Hint 1.")

    # step 1: R5 stops hearing R2 (the solution's remove_edge [2, 5]); the mark is drawn passed, step 2 shown
    toggle(page, s, 5, 2, "●")
    goto_tab(page, "Lesson")
    text = drawn(page, "✓ Step 1 passed.")
    assert "Step 2 of 2" in text and "Hint 1." not in text
    drawn(page, "✗ Not yet")           # step 2 checked on the broken design's predicted run: no spanning tree

    # step 2: R5 hears R3 (add_edge [3, 5]); 'converged' comes from the predicted run of this design
    toggle(page, s, 5, 3, "○")
    goto_tab(page, "Lesson")
    text = drawn(page, "✓ Lesson passed: all 2 steps.")
    assert "✓ Step 2 passed." in text and "✗" not in text
    assert s.lesson.progress.finished and s.lesson.progress.evaluator.simulations == 0

    # presentation mode: the lesson text reads on a projector
    goto_tab(page, "Design")
    row(page, "Presentation mode").locator("input[type=checkbox]").click()
    wait_for(lambda: s.wait_idle() and s.view.presentation, 20, what="presentation mode on")
    goto_tab(page, "Lesson")
    page.wait_for_timeout(800)
    small = page.evaluate(SMALL_TEXT_JS, 16.0)
    assert not [x for x in small if "Notification" not in x[2]], small[:12]
