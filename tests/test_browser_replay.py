"""The offline replay page in real Chromium (issue 23 item 16): its playback controls have accessible names (found
by role and name, as a screen reader finds them), viser's "Software WebGL" notice is not under the caption, and
the picture frames the formation (the robots' colours across a good part of it, each body where the recorded
camera following the leader puts it). Before: unnamed icons, the notice showing through the caption, and the
whole run framed (the formation ~60 px across, names ~10 px)."""
from __future__ import annotations

import numpy as np
import pytest
from browser_util import VIEWPORT, wait_for
from test_browser_share import _project, _shot, cam_at

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def replay_page(browser, tmp_path_factory, paper_run):
    from app.gui import replay
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    rep = replay.write(path, paper_run)
    _, msgs = replay.decode(rep.html)
    ctx = browser.new_context(viewport=VIEWPORT, offline=True)
    page = ctx.new_page()
    page.goto(path.as_uri())
    page.locator(".mantine-Slider-root").first.wait_for(timeout=30_000)
    yield page, msgs
    ctx.close()


def _box(loc) -> list[float]:
    b = loc.bounding_box()
    assert b is not None and b["width"] > 0 and b["height"] > 0
    return [b["x"], b["y"], b["width"], b["height"]]


def test_playback_controls_have_accessible_names(replay_page):
    """Pause (it plays by itself) stops the clock and becomes Play; the speed chooser and the time box are found
    by their names. (viser hides the slider's thumb, display: none: the slider is a mouse control only; the
    script names it all the same.)"""
    page, _ = replay_page
    clock = page.get_by_role("textbox", name="Time (s)")
    clock.wait_for(timeout=20_000)
    t0 = float(clock.input_value())
    wait_for(lambda: float(clock.input_value()) > t0 + 0.3, 20, what="the replay playing")
    page.get_by_role("button", name="Pause", exact=True).click()
    play = page.get_by_role("button", name="Play", exact=True)
    play.wait_for(timeout=10_000)
    page.wait_for_timeout(500)
    held = float(clock.input_value())
    page.wait_for_timeout(1500)
    assert float(clock.input_value()) == held                       # paused
    assert play.get_attribute("title") == "Play"
    for role, name in (("combobox", "Playback speed"), ("textbox", "Time (s)")):
        loc = page.get_by_role(role, name=name, exact=True)
        assert loc.count() == 1, (role, name)
        _box(loc)
    play.click()                                                     # and Play plays again
    wait_for(lambda: float(clock.input_value()) > held + 0.3, 20, what="Play to play")
    page.get_by_role("button", name="Pause", exact=True).wait_for(timeout=10_000)


def test_webgl_notice_is_not_under_the_caption(replay_page):
    """The notice (top left) and the caption's box do not intersect, and the caption is opaque."""
    page, _ = replay_page
    notice = page.locator(".mantine-Notification-root", has_text="Software WebGL")
    notice.first.wait_for(timeout=20_000)
    a, b = _box(notice.first), _box(page.locator("#fd-caption"))
    print(f"\n[replay] notice {np.round(a)}, caption {np.round(b)}")
    assert min(a[0] + a[2], b[0] + b[2]) <= max(a[0], b[0]) or min(a[1] + a[3], b[1] + b[3]) <= max(a[1], b[1])
    bg = page.locator("#fd-caption").evaluate("e => getComputedStyle(e).backgroundColor")
    assert bg in ("rgb(255, 255, 255)", "rgba(255, 255, 255, 1)"), bg


def test_the_picture_frames_the_formation(replay_page, paper_run):
    """Late in the run (the formation settled), seeking there: every follower's body colour is drawn where the
    camera recorded for that time puts it, and the five bodies lie across at least a fifth of the picture's
    height."""
    from app.gui.look import PALETTE
    page, msgs = replay_page
    slider = page.locator(".mantine-Slider-root").first
    track = _box(slider)
    page.mouse.click(track[0] + 0.8 * track[2], track[1] + track[3] / 2)      # a seek pauses the replay
    clock = page.locator("input.mantine-NumberInput-input").first             # (named or not)
    seen = [float(clock.input_value())]

    def settled() -> bool:
        page.wait_for_timeout(500)
        seen.append(float(clock.input_value()))
        return seen[-1] == seen[-2]
    wait_for(settled, 20, what="the replay paused after a seek")
    page.wait_for_timeout(500)
    t = seen[-1]
    canvas = _box(page.locator("canvas").first)
    W, H = canvas[2], canvas[3]
    img = _shot(page).astype(int)
    k = int(np.argmin(np.abs(paper_run.t - t)))
    cam = cam_at(msgs, t)
    where = []
    for i in range(paper_run.scenario.M):
        u, v = _project(cam, np.r_[paper_run.poses[k, i, :2], 0.01], W, H)
        u, v = int(round(canvas[0] + u)), int(round(canvas[1] + v))
        win = img[max(v - 12, 0):v + 13, max(u - 12, 0):u + 13]
        n = int((np.abs(win - np.asarray(PALETTE[i])).max(axis=-1) < 45).sum())
        print(f"[replay] t = {t:g} s: R{i + 1} at ({u}, {v}), {n} pixels of its colour")
        assert n > 20, (i, u, v, n)
        where.append((u, v))
    span = np.ptp(np.array(where, float), axis=0)
    print(f"[replay] the bodies span {np.round(span)} px of {W:.0f} x {H:.0f}")
    assert max(span[0] / W, span[1] / H) >= 0.2, span
