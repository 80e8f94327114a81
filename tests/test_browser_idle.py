"""A page off screen costs the server nothing (issue 11): the page reports its visibility itself, the
session stops drawing while it is hidden (the run goes on, or pauses if chosen) and draws everything anew
when it is back. Visibility is switched the way the browser does it: document.visibilityState and a
'visibilitychange' event."""
from __future__ import annotations

import collections
import time

from browser_util import click_run, reset, row, wait_for

_SET = """(state) => {
  Object.defineProperty(document, 'visibilityState', {get: () => state, configurable: true});
  document.dispatchEvent(new Event('visibilitychange'));
}"""


def _count_sent(seconds: float) -> collections.Counter:
    """The messages the server queues in the next seconds, by type."""
    from test_gui_frugal import sent
    with sent() as count:
        time.sleep(seconds)
    by_type: collections.Counter = collections.Counter()
    for (kind, _), n in count.items():
        by_type[kind] += n
    return by_type


def test_a_hidden_page_is_not_drawn_and_is_drawn_again_when_back(tab):
    page, s = tab
    reset(page, s)
    probe = page.get_by_text("Page on screen")
    wait_for(lambda: probe.count() == 0 or not probe.is_visible(), 5, what="the page to hide its probe")
    click_run(page, "Play")
    wait_for(lambda: s.sim_t > 0.5, 30, what="the run to play")
    playing = _count_sent(2.0)
    assert playing["SetPositionMessage"] + playing["SceneNodeUpdateMessage"] > 5     # a playing page is drawn

    page.evaluate(_SET, "hidden")
    wait_for(lambda: s.view.hidden, 20, what="the session to learn the page is hidden")
    time.sleep(0.5)
    t0 = s.sim_t
    hidden = _count_sent(2.0)
    assert hidden["SetPositionMessage"] + hidden["SceneNodeUpdateMessage"] + hidden["GuiUpdateMessage"] == 0, hidden
    assert s.playing and s.sim_t > t0 + 0.5                     # the run goes on, undrawn

    page.evaluate(_SET, "visible")
    wait_for(lambda: not s.view.hidden, 20, what="the page to be back")

    def shown_t() -> float:
        return float(page.locator("body").inner_text().split("t = ", 1)[1].split(" s", 1)[0])
    wait_for(lambda: abs(shown_t() - s.sim_t) < 1.0, 20, what="the status to show the run's time again")
    click_run(page, "Pause")


def test_pause_while_hidden_pauses_and_resumes_the_run(tab):
    page, s = tab
    reset(page, s)
    row(page, "Pause while hidden").locator("input[type=checkbox]").check()
    wait_for(lambda: s.wait_idle() and s.view.pause_hidden, 20, what="the choice to reach the session")
    click_run(page, "Play")
    wait_for(lambda: s.sim_t > 0.3, 30, what="the run to play")
    page.evaluate(_SET, "hidden")
    wait_for(lambda: s.view.hidden and not s.playing, 20, what="the run to pause with the page hidden")
    t0 = s.sim_t
    time.sleep(1.0)
    assert s.sim_t == t0
    page.evaluate(_SET, "visible")
    wait_for(lambda: s.playing and s.sim_t > t0, 20, what="the run to resume")
    click_run(page, "Pause")
    row(page, "Pause while hidden").locator("input[type=checkbox]").uncheck()
    wait_for(lambda: s.wait_idle() and not s.view.pause_hidden, 20, what="the choice to be off again")
