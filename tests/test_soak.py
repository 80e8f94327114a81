"""Soak test: one browser session simulating continuously for SOAK_SECONDS (default 600 s = 10 min).

Guards the memory caps of a live session (app.gui HISTORY_CAP for the plot histories and the
Simulation's own record, TRAIL_CAP for the trails): without them the history and trail lengths pass
their caps after HISTORY_CAP steps and the length assertions fail. Also checks that nothing is logged
(no 'Traceback' on stderr, no session error), that the server's RSS stays bounded, and that the session
still answers a click at the end.

    SOAK_SECONDS=600 python -m pytest -q -s tests/test_soak.py     # the full 10 minutes
    SOAK_SECONDS=60  python -m pytest -q -s tests/test_soak.py     # a quick check

Env: SOAK_SECONDS (default 600), SOAK_SPEED (default '4x': ~40 steps/s so the caps are passed early),
SOAK_OUT (JSON file for the figures; default <tmp>/soak.json), SOAK_RENDERING (default 1; 0: the page's WebGL
context is lost once loaded, so the page still receives and applies every scene, plot and panel message but
no longer draws: what the soak guards is server-side, and .ci/run runs it so beside the other tests),
SOAK_LEAK_MB_PER_MIN (default 0; > 0 holds that much more memory every minute in the server's process, a
deliberate leak that the no-steady-climb check must catch).
"""
from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from browser_util import (CHROMIUM, CLICK_PROBE_JS, LOSE_WEBGL_JS, click_run, close_notifications, launch_browser,
                          open_page, rss_mb, upload, wait_for)
from soak_util import climb_mb_per_min

pytestmark = [pytest.mark.browser, pytest.mark.slow]

sync_api = pytest.importorskip("playwright.sync_api")

SOAK_SECONDS = float(os.environ.get("SOAK_SECONDS", "600"))
SOAK_SPEED = os.environ.get("SOAK_SPEED", "4x")
SOAK_RENDERING = os.environ.get("SOAK_RENDERING", "1") != "0"
SOAK_LEAK_MB_PER_MIN = float(os.environ.get("SOAK_LEAK_MB_PER_MIN", "0"))
SAMPLE_EVERY = 10.0


def _lengths(s):
    from app.gui import HISTORY_CAP
    n = s.live.lengths()
    return {
        "hist": n["record"],              # what the plots are drawn from: the engine's record
        "trail": n["trail"],
        "sim_record": max(n["record"], n["inputs"]),
        "cons": n["consensus"],
        "notifications": len(s.notifications),
        "queue": s.pending_intents,
        "cap_hist": HISTORY_CAP,
    }


def test_soak_continuous_simulation(tmp_path, capfd):
    from app.gui import HISTORY_CAP, SPEEDS, TRAIL_CAP, serve
    from app.gui import intents as it
    from core.limits import GUI_MAX_STEPS

    if not os.path.exists(CHROMIUM):
        pytest.skip("no /usr/bin/chromium")
    assert SOAK_SPEED in SPEEDS, SOAK_SPEED
    out_path = os.environ.get("SOAK_OUT") or str(tmp_path / "soak.json")

    thread_errors = []
    old_hook = threading.excepthook
    threading.excepthook = lambda a: (thread_errors.append(repr(a.exc_value)), old_hook(a))

    d = serve(port=0, block=False)
    try:
        with sync_api.sync_playwright() as pw:
            browser = launch_browser(pw)
            page, s = open_page(browser, d)
            # a long run within the browser's step limit (paper preset, T = 0.1 s: 20 000 steps = 2000 s)
            P = json.loads((Path(__file__).resolve().parents[1] / "presets" / "paper-section-vi.json").read_text())
            P["name"] = "Soak"
            P["duration"] = GUI_MAX_STEPS * P["mpc"]["T"]
            upload(page, s, "soak.json", json.dumps(P).encode())
            wait_for(lambda: s.preset.name == "Soak", 30, what="the soak preset")
            s.post(it.SetSpeed(SOAK_SPEED))
            s.wait_idle()
            close_notifications(page)
            page.evaluate(CLICK_PROBE_JS)
            if not SOAK_RENDERING:
                assert any(page.evaluate(LOSE_WEBGL_JS)), "no WebGL canvas to stop drawing"
            leak: list[bytes] = []

            rss0 = rss_mb()
            t0 = time.monotonic()
            click_run(page, "Play")
            wait_for(lambda: s.sim_k > 0, 60, what="the run to start")
            samples, restarts, steps_before = [], 0, 0
            next_sample = t0
            while True:
                now = time.monotonic()
                el = now - t0
                if not s.playing:            # finished (or stopped): start again, keep simulating
                    assert not s.sim.stopped, f"the run stopped: {s.message}"
                    steps_before += s.sim_k
                    restarts += 1
                    click_run(page, "Reset")
                    wait_for(lambda: s.sim_k == 0 and not s.playing, 30, what="reset")
                    click_run(page, "Play")
                    wait_for(lambda: s.playing, 30, what="play after reset")
                if now >= next_sample or el >= SOAK_SECONDS:
                    if SOAK_LEAK_MB_PER_MIN > 0:        # written bytes, so that the pages are really resident
                        leak.append(b"\x5a" * int(SOAK_LEAK_MB_PER_MIN * SAMPLE_EVERY / 60 * 2 ** 20))
                    L = _lengths(s)
                    heap = None
                    try:
                        heap = page.evaluate("() => performance.memory ? performance.memory.usedJSHeapSize : null")
                    except Exception:
                        pass
                    samples.append({"t": round(el, 1), "rss_mb": round(rss_mb(), 1), "sim_t": round(s.sim_t, 1),
                                    "steps": steps_before + s.sim_k, "threads": threading.active_count(),
                                    "browser_heap_mb": None if heap is None else round(heap / 2 ** 20, 1), **L})
                    next_sample += SAMPLE_EVERY
                    with capfd.disabled():
                        print(f"[soak] {samples[-1]}", flush=True)
                if el >= SOAK_SECONDS:
                    break
                time.sleep(0.5)

            # still responsive: Pause and Step act
            page.evaluate("() => { window.__lastClickEpochMs = null; }")
            t_click = time.time()
            click_run(page, "Pause")
            wait_for(lambda: not s.playing, 60, interval=0.005, what="pause at the end")
            t_eff = time.time()
            pause_lat = t_eff - t_click
            ev = page.evaluate("() => window.__lastClickEpochMs")
            pause_evt = None if ev is None else max(0.0, t_eff - ev / 1000.0)
            s.wait_idle()
            k = s.sim_k
            click_run(page, "Step")
            wait_for(lambda: s.sim_k == k + 1, 30, what="a step at the end")
            total_steps = steps_before + s.sim_k
            page.context.close()
            browser.close()
        errors = list(s.errors)
    finally:
        threading.excepthook = old_hook
        d.stop()

    err = capfd.readouterr().err
    rss = [x["rss_mb"] for x in samples]
    late = [x for x in samples if x["t"] >= 0.3 * SOAK_SECONDS]
    late_rss = np.array([x["rss_mb"] for x in late])
    slope = float(np.polyfit(np.array([x["t"] for x in late]), late_rss, 1)[0]) if len(late) >= 3 else 0.0
    climb = climb_mb_per_min([x["t"] for x in late], late_rss)
    fig = {"soak_seconds": SOAK_SECONDS, "speed": SOAK_SPEED, "steps_simulated": total_steps,
           "simulated_seconds": round(total_steps * 0.1, 1), "restarts": restarts,
           "rss_before_play_mb": round(rss0, 1), "rss_start_mb": rss[0], "rss_end_mb": rss[-1],
           "rss_peak_mb": max(rss), "rss_growth_last70pct_mb": round(float(late_rss.max() - late_rss[0]), 1),
           "rss_slope_last70pct_mb_per_min": round(slope * 60, 3),
           "rss_climb_last70pct_mb_per_min": round(climb, 3), "rendering": SOAK_RENDERING,
           "deliberate_leak_mb_per_min": SOAK_LEAK_MB_PER_MIN,
           "max_hist_len": max(x["hist"] for x in samples), "history_cap": HISTORY_CAP,
           "max_trail_len": max(x["trail"] for x in samples), "trail_cap": TRAIL_CAP,
           "max_sim_record_len": max(x["sim_record"] for x in samples),
           "browser_heap_mb_start_end": [samples[0]["browser_heap_mb"], samples[-1]["browser_heap_mb"]],
           "pause_click_to_effect_s": round(pause_lat, 3),
           "pause_event_to_effect_s": None if pause_evt is None else round(pause_evt, 3), "samples": samples}
    with open(out_path, "w") as f:
        json.dump(fig, f, indent=1)
    summary = {k: v for k, v in fig.items() if k != "samples"}
    with capfd.disabled():
        print(f"\n[soak] figures written to {out_path}\n[soak] {json.dumps(summary)}", flush=True)

    # nothing logged
    assert "Traceback" not in err, err[-3000:]
    assert not errors, errors
    assert not thread_errors, thread_errors
    # bounded histories: at or below their caps, and the caps were reached (so they were exercised)
    assert fig["max_hist_len"] <= HISTORY_CAP
    assert fig["max_trail_len"] <= TRAIL_CAP
    assert fig["max_sim_record_len"] <= HISTORY_CAP
    if total_steps > HISTORY_CAP + 10 and restarts == 0:
        assert fig["max_hist_len"] == HISTORY_CAP and fig["max_trail_len"] == TRAIL_CAP
    # bounded memory: small growth after the warm-up, and no steady climb (< 1.5 MB/min, i.e. < 90 MB/h): the
    # slope without the largest single rise (soak_util.climb_mb_per_min), as a one-off step is no climb
    assert fig["rss_growth_last70pct_mb"] < 60, fig
    if SOAK_SECONDS >= 300:
        assert climb < 1.5, fig
    # it really simulated all the time
    assert total_steps > 0.25 * SOAK_SECONDS * 10 * float(SOAK_SPEED[:-1]), fig
    assert pause_lat < 60, fig                      # incl. Playwright's waits for SwiftShader frames
    assert pause_evt is None or pause_evt < 5, fig  # the DOM click event to the server-side effect
