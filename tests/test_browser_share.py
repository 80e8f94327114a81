"""The exported replay in real Chromium, opened from disk with the network switched off: the robots move
while it plays, and the time slider seeks (forwards and back) to where trajectory.csv has them."""
from __future__ import annotations

import math

import numpy as np
import pytest
from browser_util import VIEWPORT, click_run, goto_tab, reset, row, wait_for

pytestmark = pytest.mark.browser

R1 = np.array((31, 119, 180))       # look.PALETTE[0]


@pytest.fixture(scope="module")
def replay_file(tmp_path_factory, paper_run):
    from app.gui import replay
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    rep = replay.write(path, paper_run)
    _, msgs = replay.decode(rep.html)
    return path, msgs


def cam_at(msgs, t: float) -> dict:
    """The recorded camera at replay time t s: the last message of each SetCamera kind at or before t (the
    replay's camera follows the formation)."""
    return {m["type"]: m for tm, m in msgs if m["type"].startswith("SetCamera") and tm <= t + 1e-9}


def _project(cam: dict, p: np.ndarray, W: float, H: float) -> tuple[float, float]:
    """World point -> CSS pixel for the recorded initial camera (position, look_at, fov; +z up)."""
    c = np.asarray(cam["SetCameraPositionMessage"]["position"], float)
    at = np.asarray(cam["SetCameraLookAtMessage"]["look_at"], float)
    fov = float(cam["SetCameraFovMessage"]["fov"])
    fwd = (at - c) / np.linalg.norm(at - c)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    d = p - c
    f = (H / 2) / math.tan(fov / 2)
    return W / 2 + f * (d @ right) / (d @ fwd), H / 2 + f * (d @ down) / (d @ fwd)


def _window(img: np.ndarray, u: float, v: float, r: int = 10) -> np.ndarray:
    u0, v0 = int(round(u)), int(round(v))
    return img[max(v0 - r, 0):v0 + r + 1, max(u0 - r, 0):u0 + r + 1, :3].astype(int)


def _body_near(img: np.ndarray, u: float, v: float) -> int:
    """Pixels of R1's body colour (within a tolerance for shading) in a 21 x 21 window around (u, v)."""
    return int((np.abs(_window(img, u, v) - R1).max(axis=-1) < 45).sum())


def _r1_near(img: np.ndarray, u: float, v: float) -> int:
    """Pixels of R1's body or its (lighter drawn) trail near (u, v): blue well above red, green above red
    (no other of the paper's five colours, the grid or the leader's grey is like that)."""
    w = _window(img, u, v)
    return int(((w[..., 2] - w[..., 0] > 60) & (w[..., 1] > w[..., 0])).sum())


def _shot(page) -> np.ndarray:
    from io import BytesIO

    from PIL import Image
    return np.asarray(Image.open(BytesIO(page.screenshot())).convert("RGB"))


def test_replay_plays_offline_and_the_slider_seeks(browser, replay_file, paper_run):
    path, msgs = replay_file
    ctx = browser.new_context(viewport=VIEWPORT, offline=True)
    asked: list[str] = []

    def route(r):                    # the network is off; anything but the file itself is refused and noted
        url = r.request.url
        if url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            asked.append(url)
            r.abort()
    ctx.route("**/*", route)
    page = ctx.new_page()
    try:
        page.goto(path.as_uri())
        page.locator("#fd-caption", has_text="Paper, Section VI").wait_for(timeout=20_000)
        slider = page.locator(".mantine-Slider-root").first
        slider.wait_for(timeout=20_000)
        clock = page.locator("input.mantine-NumberInput-input").first

        # it plays by itself: the clock advances
        t0 = float(clock.input_value())
        wait_for(lambda: float(clock.input_value()) > t0 + 0.5, timeout=15, what="the replay's clock to advance")

        canvas = page.locator("canvas").first.bounding_box()
        assert canvas is not None
        W, H = canvas["width"], canvas["height"]
        track = slider.bounding_box()
        assert track is not None

        def seek(frac: float) -> float:
            """Click the slider at frac of its length; the time it settles at (a seek pauses the replay)."""
            page.mouse.click(track["x"] + frac * track["width"], track["y"] + track["height"] / 2)
            seen = [float(clock.input_value())]

            def settled() -> bool:
                page.wait_for_timeout(500)
                seen.append(float(clock.input_value()))
                return seen[-1] == seen[-2]
            wait_for(settled, timeout=20, what="the replay to stay paused after a seek")
            page.wait_for_timeout(300)
            return seen[-1]

        def r1_at(t: float, shown: float, check: bool = True) -> tuple[float, float]:
            """R1's pose at t s in the picture of replay time shown s (the camera then), CSS px on screen."""
            k = int(np.argmin(np.abs(paper_run.t - t)))
            x, y = paper_run.poses[k, 0, :2]
            u, v = _project(cam_at(msgs, shown), np.array([x, y, 0.01]), W, H)
            assert not check or (12 <= u <= W - 12 and 12 <= v <= H - 12), (t, shown, u, v)   # in the picture
            return canvas["x"] + u, canvas["y"] + v

        def elsewhere(shown: float, sign: float) -> tuple[float, float]:
            """Where R1 is 0.3 .. 1.5 s before (sign -1) or after (+1) shown, in the picture of shown: the
            farthest such place still in it, at least 30 px from R1's body then (the camera follows)."""
            now = np.array(r1_at(shown, shown))
            for dt in np.arange(1.5, 0.29, -0.1):
                p = np.array(r1_at(shown + sign * dt, shown, check=False))
                inside = 12 <= p[0] - canvas["x"] <= W - 12 and 12 <= p[1] - canvas["y"] <= H - 12
                if inside and np.hypot(*(p - now)) >= 30:
                    return float(p[0]), float(p[1])
            raise AssertionError(f"R1 stays within 30 px around {shown} s")

        t_late = seek(0.8)
        assert 22.0 < t_late < 26.0
        late = r1_at(t_late, t_late)
        img = _shot(page)
        assert _body_near(img, *late) > 5                                # R1 is where the CSV has it then
        assert _r1_near(img, *elsewhere(t_late, -1)) > 5                 # (its trail passed there)

        t_early = seek(0.12)                                             # backwards
        assert 2.5 < t_early < 5.0
        img2 = _shot(page)
        here = r1_at(t_early, t_early)
        assert _body_near(img2, *here) > 5
        assert _r1_near(img2, *elsewhere(t_early, +1)) == 0              # neither R1 nor its trail there yet
        assert asked == []
    finally:
        ctx.close()


def test_share_tab_downloads_the_run(tab, tmp_path):
    """The Share tab's buttons hand the browser the run so far: a replay page whose last poses are the
    session's, a GIF of 2 frames per simulated second, a plot as SVG and PNG, and the view as PNG."""
    from io import BytesIO

    from PIL import Image

    from app.gui import replay
    page, s = tab
    reset(page, s)
    click_run(page, "Play")
    wait_for(lambda: s.sim_k >= 10, 30, what="ten steps")
    click_run(page, "Pause")
    wait_for(lambda: s.wait_idle() and not s.playing, 30, what="the pause")
    k = s.sim_k
    goto_tab(page, "Share")

    def download(button: str):
        with page.expect_download(timeout=30_000) as dl:
            page.get_by_role("button", name=button).click()
        path = tmp_path / dl.value.suggested_filename
        dl.value.save_as(path)
        return path

    html = download("Export replay (HTML)")
    assert html.name == "Paper-Section-VI-replay.html"
    _, msgs = replay.decode(html.read_text(encoding="utf-8"))
    assert len({t for t, _ in msgs}) == k + 1                   # t = 0 .. k T
    from test_share import _replayed_states
    states = _replayed_states(html.read_text(encoding="utf-8"))[1]
    last = states[max(states)]["/robots/R1"][0]
    assert np.allclose(last[:2], s.sim.history("poses")[-1, 0, :2], atol=1e-6, rtol=0)     # float32 on the wire

    row(page, "Frames per second").locator("input").fill("2")
    wait_for(lambda: s.views.panels.share.fps.value == 2, 10, what="the frame rate")
    gif = download("Animation (GIF)")
    with Image.open(gif) as im:
        assert im.n_frames == int(np.floor(k * 0.1 * 2 + 1e-9)) + 1 and im.size == (800, 600)    # 2 per s

    svg = download("Save plot (SVG)").read_text(encoding="utf-8")
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg and "R1" in svg and "heading consensus" in svg
    png = download("Save plot (PNG)")
    assert png.name == "Paper-Section-VI-e1.png" and png.read_bytes().startswith(b"\x89PNG")

    view = download("Save the view (PNG)")
    with Image.open(BytesIO(view.read_bytes())) as im:
        a = np.asarray(im.convert("RGB"))
    assert a.shape[0] > 100 and a.shape[1] > 100
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 20         # the scene, not a blank image
    assert not s.errors
