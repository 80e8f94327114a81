"""Helpers for the browser tests: headless Debian Chromium through Playwright, viser selectors."""
from __future__ import annotations

import io
import time

import numpy as np

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
VIEWPORT = {"width": 1280, "height": 800}


def wait_for(pred, timeout=30.0, interval=0.05, what="condition"):
    """Poll pred() until truthy; return its value or raise AssertionError after timeout s."""
    end = time.monotonic() + timeout
    last_exc = None
    while time.monotonic() < end:
        try:
            v = pred()
            if v:
                return v
        except Exception as e:   # a transient state while the page or server updates
            last_exc = e
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}"
                         + (f" (last error: {last_exc!r})" if last_exc else ""))


def dismiss_webgl_toast(page, timeout=8.0):
    loc = page.locator(".mantine-Notification-root", has_text="Software WebGL")
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if loc.count():
            try:
                loc.first.locator("button").first.dispatch_event("click")
            except Exception:
                pass
            return True
        time.sleep(0.1)
    return False


def open_page(browser, designer, timeout=60.0, viewport=None, init_script=None):
    """A new page (own context, viewport default VIEWPORT; init_script: JavaScript run before the page's own)
    connected to the designer; returns (page, session)."""
    before = set(designer.sessions)
    ctx = browser.new_context(viewport=viewport or VIEWPORT, accept_downloads=True)
    if init_script is not None:
        ctx.add_init_script(init_script)
    page = ctx.new_page()
    page.set_default_timeout(timeout * 1000)
    page.goto(f"http://127.0.0.1:{designer.port}/")
    page.get_by_role("tab", name="Design").wait_for(timeout=timeout * 1000)
    new = wait_for(lambda: sorted(set(designer.sessions) - before), timeout=timeout, what="a new session")
    sid = new[-1]
    session = designer.sessions[sid]
    dismiss_webgl_toast(page)
    return page, session


def row(page, label):
    return page.locator(f"xpath=//label[normalize-space()='{label}']"
                        "/ancestor::div[contains(@class,'mantine-Flex-root')][1]")


def project(client, p_world, W=VIEWPORT["width"], H=VIEWPORT["height"]):
    """World point -> CSS pixel (u, v) for the client's current camera (viser-notes 4.3)."""
    import viser
    cam = client.camera
    R = viser.transforms.SO3(np.asarray(cam.wxyz)).as_matrix()
    pc = R.T @ (np.asarray(p_world, float) - np.asarray(cam.position, float))
    f = (H / 2) / np.tan(cam.fov / 2)
    return W / 2 + f * pc[0] / pc[2], H / 2 + f * pc[1] / pc[2]


def unproject(client, u, v, z, W=VIEWPORT["width"], H=VIEWPORT["height"]):
    """CSS pixel (u, v) -> the world point at height z under it (the inverse of project)."""
    import viser
    cam = client.camera
    R = viser.transforms.SO3(np.asarray(cam.wxyz, float)).as_matrix()
    f = (H / 2) / np.tan(cam.fov / 2)
    d = R @ np.array([(u - W / 2) / f, (v - H / 2) / f, 1.0])
    pos = np.asarray(cam.position, float)
    return pos + (z - pos[2]) / d[2] * d


def world_per_px(client, p_world, H=VIEWPORT["height"]):
    cam = client.camera
    import viser
    R = viser.transforms.SO3(np.asarray(cam.wxyz)).as_matrix()
    depth = (R.T @ (np.asarray(p_world, float) - np.asarray(cam.position, float)))[2]
    return 2 * depth * np.tan(cam.fov / 2) / H


# ------------------------------------------------------------------ helpers for the reliability tests

def launch_browser(pw):
    """Debian chromium through Playwright (never `playwright install`)."""
    return pw.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)


def click_run(page, what):
    """Press Play / Pause / Step / Reset in the 'Run' button group."""
    row(page, "Run").get_by_role("button", name=what, exact=True).click()


def reset(page, s, timeout=30):
    """Press Reset and wait until the session is back at t = 0, paused."""
    click_run(page, "Reset")
    wait_for(lambda: s.wait_idle() and s.sim_k == 0 and not s.playing, timeout, what="reset")


def goto_tab(page, name):
    page.get_by_role("tab", name=name).click()
    page.wait_for_timeout(150)


def notification(page, text):
    return page.locator(".mantine-Notification-root", has_text=text)


def close_notifications(page):
    """Close every notification on the page (refusals stay until closed)."""
    page.evaluate("""() => document.querySelectorAll('.mantine-Notification-root button')
                           .forEach(b => b.click())""")


def upload(page, session, name, data: bytes, mime="application/json"):
    """Put a file into the hidden input of the session's 'Load JSON file' button (Presets tab)."""
    goto_tab(page, "Presets")
    page.locator(f"[id='{session.views.panels.presets.upload_input_id}']").set_input_files(
        files=[{"name": name, "mimeType": mime, "buffer": data}])


def rss_mb() -> float:
    """Resident memory of this process (the in-process server), MB, from /proc/self/status."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def percentile(xs, q):
    """The q-th percentile (0..100) by linear interpolation (numpy's default)."""
    return float(np.percentile(np.asarray(xs, float), q))


def shot(page) -> np.ndarray:
    """The page as an (H, W, 3) int array (kept in memory)."""
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)


def colour_near(img, u, v, rgb, r=10, tol=45) -> int:
    """Pixels within tol of rgb in the (2r+1)^2 window around (u, v)."""
    u0, v0 = int(round(u)), int(round(v))
    w = img[max(v0 - r, 0):v0 + r + 1, max(u0 - r, 0):u0 + r + 1]
    return int((np.abs(w - np.asarray(rgb)).max(axis=-1) <= tol).sum())


def label_ink(img, u, v, up=24, half=18, down=4) -> int:
    """Dark grey pixels (a label's glyphs: viser draws them black, antialiased, on a white box) in the box from up
    px above (u, v) to down px below it, half px either side: where a bottom-centre label anchored at (u, v) is
    drawn."""
    u0, v0 = int(round(u)), int(round(v))
    w = img[max(v0 - up, 0):max(v0 + down, 0), max(u0 - half, 0):max(u0 + half + 1, 0)]
    return int(((w.max(axis=-1) < 80) & (np.ptp(w, axis=-1) < 20)).sum()) if w.size else 0


# A capture-phase listener: the epoch time (ms) at which the page handled the last click event.
CLICK_PROBE_JS = """(() => { window.__lastClickEpochMs = null;
  document.addEventListener('click', () => { window.__lastClickEpochMs = performance.timeOrigin + performance.now(); },
                            true); })()"""


async def async_open_page(browser, designer, viewport, timeout=90.0, init_scripts=()):
    """Async Playwright: a new context+page connected to the designer; returns (page, session)."""
    import asyncio
    before = set(designer.sessions)
    ctx = await browser.new_context(viewport=viewport, accept_downloads=True)
    await ctx.add_init_script(CLICK_PROBE_JS)
    for js in init_scripts:
        await ctx.add_init_script(js)
    page = await ctx.new_page()
    page.set_default_timeout(timeout * 1000)
    await page.goto(f"http://127.0.0.1:{designer.port}/")
    await page.get_by_role("tab", name="Design").wait_for(timeout=timeout * 1000)
    end = time.monotonic() + timeout
    while True:
        new = sorted(set(designer.sessions) - before)
        if new:
            break
        if time.monotonic() > end:
            raise AssertionError("no new session")
        await asyncio.sleep(0.05)
    session = designer.sessions[new[-1]]
    loc = page.locator(".mantine-Notification-root", has_text="Software WebGL")
    for _ in range(40):
        if await loc.count():
            try:
                await loc.first.locator("button").first.dispatch_event("click")
            except Exception:
                pass
            break
        await asyncio.sleep(0.1)
    return page, session


async def async_wait_for(pred, timeout=30.0, interval=0.005, what="condition"):
    """Poll pred() from the event loop; return time.time() at which it first held."""
    import asyncio
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return time.time()
        await asyncio.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")




LOSE_WEBGL_JS = """() => [...document.querySelectorAll('canvas')].map(c => {
  const g = c.getContext('webgl2') || c.getContext('webgl');
  const e = g && g.getExtension('WEBGL_lose_context');
  if (e) { e.loseContext(); return true; } return false; })"""


def clear_notifications(page, timeout=20.0):
    """Close notifications until none is left (the client shows a few at a time and queues the rest)."""
    end = time.monotonic() + timeout
    loc = page.locator(".mantine-Notification-root")
    while time.monotonic() < end:
        if loc.count() == 0:
            page.wait_for_timeout(300)          # a queued one may still be on its way in
            if loc.count() == 0:
                return True
        close_notifications(page)
        page.wait_for_timeout(200)
    return False
