"""Issue 23, item 11, in real headless Chromium at a projector's 1600 x 900: in the Whole-run view the scale bar
and its length are drawn on the visible part of the page (left of the panel, wholly above the bottom edge) and
on no robot, by default and in presentation mode, at the start and as the run goes on. Checked on the pixels of
a screenshot kept in memory, at the places the scene's own state and the camera project to
(test_browser_scene_marks._check_scale). Before: the bar travelled 3 body sizes under the slots and in
wedge-to-line its "1 m" fell below the page (914-934 px of 900)."""
from __future__ import annotations

import pytest
from browser_util import wait_for
from test_browser_scene import settle
from test_browser_scene_marks import _check_scale, _plain, projector  # noqa: F401  (the 1600 x 900 page)

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


def _whole_run(page, s) -> None:
    from app.gui import intents as it
    s.post(it.SetView("run"))
    wait_for(lambda: s.wait_idle() and not s.view.follow, 20, what="the whole-run view")
    settle(page, s, 2500)


@pytest.mark.parametrize("presenting", [False, True], ids=["default", "presentation"])
def test_whole_run_scale_bar_on_screen_and_off_the_robots(projector, presenting):  # noqa: F811
    from app.gui import design_edits as gd
    from app.gui import intents as it
    page, s = projector
    s.post(it.LoadBundled(next(label for label, path in gd.bundled_presets() if path.name == "wedge-to-line.json")))
    wait_for(lambda: s.wait_idle() and s.preset.name.startswith("Wedge"), 30, what="wedge-to-line loaded")
    s.post(it.Reset())
    _plain(s)
    s.post(it.SetPresentation(presenting))
    wait_for(lambda: s.wait_idle() and s.view.presentation == presenting, 20, what="the presentation mode")
    wait_for(lambda: s.pred_result is not None, 60, what="the run's prediction (the view frames it)")
    _whole_run(page, s)
    _check_scale(page, s, "whole run, t = 0")
    s.post(it.SetSpeed("8x"))
    for t in (20.0, 45.0):
        s.post(it.Play())
        wait_for(lambda t=t: s.sim_t >= t, 180, what=f"t = {t} s")
        s.post(it.Pause())
        wait_for(lambda: s.wait_idle() and not s.playing, 20, what="pause")
        settle(page, s, 2000)
        _check_scale(page, s, f"whole run, t = {s.sim_t:.1f} s")
    s.post(it.SetPresentation(False))
    s.post(it.Reset())
    s.post(it.SetView("follow"))
    settle(page, s, 300)
