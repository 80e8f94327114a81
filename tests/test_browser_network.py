"""The imperfect network in the page, in real headless Chromium (Playwright, Debian chromium): the Network
parameters typed live, a refused value, the status line's network words and the range circle."""
from __future__ import annotations

import pytest
from browser_util import click_run, goto_tab, notification, reset, row, wait_for

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


def _type(page, label, text):
    box = row(page, label).locator("input").first
    box.click()
    box.fill(text)
    box.press("Tab")


def test_network_parameters_live_status_and_range_circle(tab):
    page, s = tab
    reset(page, s)
    goto_tab(page, "Parameters")
    # the Network folder is open when the tab opens (issue 23 item 18: no main control in a closed folder)
    row(page, "Loss: fraction of messages lost").wait_for()
    _type(page, "Loss: fraction of messages lost", "0.3")
    wait_for(lambda: s.wait_idle() and s.preset.network is not None and s.preset.network.loss == 0.3, 20,
             what="loss 0.3")
    _type(page, "Range (m)", "1.2")
    wait_for(lambda: s.wait_idle() and s.preset.network.range == 1.2, 20, what="range 1.2")
    click_run(page, "Step")
    wait_for(lambda: s.wait_idle() and s.sim_k == 1, 20, what="one step")
    page.get_by_text("Network now:").first.wait_for()
    assert s.sim.network is not None and s.views.network.range_circle.visible
    assert not s.sim.network.last_delivered.all()                  # R1->R4 and R2->R5 start 1.4 m apart
    _type(page, "Loss: fraction of messages lost", "1.5")
    notification(page, "network.loss").first.wait_for()
    s.wait_idle()
    assert s.preset.network.loss == 0.3 and s.sim.scenario.network.loss == 0.3
    _type(page, "Range (m)", "")
    _type(page, "Loss: fraction of messages lost", "0")
    wait_for(lambda: s.wait_idle() and s.sim.network is None, 20, what="the perfect network again")
    wait_for(lambda: not s.views.network.range_circle.visible, 20, what="the range circle hidden (next frame)")
    assert not s.errors, s.errors
