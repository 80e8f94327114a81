"""Helpers for the browser tests: headless Debian Chromium through Playwright, viser selectors."""
from __future__ import annotations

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


def open_page(browser, designer, timeout=60.0):
    """A new page (own context) connected to the designer; returns (page, session)."""
    before = set(designer.sessions)
    ctx = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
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


def world_per_px(client, p_world, H=VIEWPORT["height"]):
    cam = client.camera
    import viser
    R = viser.transforms.SO3(np.asarray(cam.wxyz)).as_matrix()
    depth = (R.T @ (np.asarray(p_world, float) - np.asarray(cam.position, float)))[2]
    return 2 * depth * np.tan(cam.fov / 2) / H
