"""Load test: LOAD_SESSIONS (default 20) browser tabs against ONE designer, each with its own design and
its own running simulation, all clicked concurrently.

Guards the per-tab isolation of app.gui (every Session builds its scene and panel with client.scene /
client.gui and owns its Preset): if a session wrote to the shared server.gui / server.scene or shared a
design, the names, R values and run states checked below would leak between tabs and the test fails.
Reports the latency from a Playwright click (Pause / Step / Play) to the server-side effect, two ways:

* click->effect: from the Playwright ``click()`` call to the session state changing. It includes
  Playwright's actionability waits (two stable animation frames), so it mostly measures how slowly 20
  software-rendered (SwiftShader) WebGL pages draw on this machine.
* event->effect: from the moment the page handled the DOM click event (capture listener) to the
  session state changing: the client's message path (web worker, websocket), the viser callback and the
  session worker.
* callback->effect: from the viser callback posting the intent to the session state changing (the
  session worker alone).

    python -m pytest -q -s tests/test_load.py           # figures also in $LOAD_OUT (default <tmp>/load.json)
"""
from __future__ import annotations

import asyncio
import json
import os
import re
import sys
import time
from pathlib import Path

import pytest

from browser_util import ARGS, CHROMIUM, async_open_page, async_wait_for, percentile, row, LOSE_WEBGL_JS

pytestmark = pytest.mark.browser

async_api = pytest.importorskip("playwright.async_api")

N_SESSIONS = int(os.environ.get("LOAD_SESSIONS", "20"))
ROUNDS = int(os.environ.get("LOAD_ROUNDS", "1"))
VIEWPORT = {"width": 800, "height": 600}
# How many tabs keep drawing their 3D view (default 0). The viser client redraws its WebGL canvas
# continuously; software-rendered (SwiftShader) canvases in one headless Chromium share its single GPU
# process on this 2-core machine (measured: 4 idle drawing tabs -> 117-150 % CPU in the GPU process, each
# new tab then took 15-20 s to open; with 1 drawing tab among 20, one click in it took 41 s), while real
# users each draw on their own machine. So the tabs drop their WebGL context (WEBGL_lose_context) once
# loaded: their client still receives and applies every scene, plot and panel message, only the drawing
# stops. Drawing in the browser is covered by tests/test_browser.py and tests/test_soak.py.
LOAD_RENDERING = int(os.environ.get("LOAD_RENDERING", "0"))
# What is asserted is behaviour, each tab judged on its own: its Play starts its own run, that run goes on
# (relative to where it was when the tab's click landed, however long another tab waited), its design
# stays its own. The latencies are reported ($LOAD_OUT), not bounded: on a loaded CI machine one tab's
# click once took ~10 min to land. How fast sessions answer is measured by `bench --classroom`.
PROGRESS_WAIT_S = 300.0    # generous: a run to move on after its tab's click, or to have played to its end


def _log(msg):
    print(f"[load] {msg}", file=sys.__stdout__, flush=True)


def _name(i):
    return f"Load-{i:02d}"


async def _set_text(page, label, value):
    box = row(page, label).locator("input, textarea").first
    await box.fill(value)
    await box.press("Tab")          # blur: the value is sent; the session applies it after a typing pause


_POSTED: dict[int, list[tuple[str, float]]] = {}


def _record_posts(s):
    """Note when each intent reaches the session (the GUI callbacks post through Session.post)."""
    posted = _POSTED[s.client_id] = []
    s.on_intent(lambda intent: posted.append((type(intent).__name__.lower(), time.time())))


async def _timed_click(page, s, button, effect, what, samples):
    """Click a Run button, wait for effect(); append (button, click->effect, event->effect,
    callback->effect) to samples."""
    await page.evaluate("() => { window.__lastClickEpochMs = null; }")
    n = len(_POSTED[s.client_id])
    t0 = time.time()
    await row(page, "Run").get_by_role("button", name=button, exact=True).click(timeout=300_000)
    t_eff = await async_wait_for(effect, PROGRESS_WAIT_S, what=what)
    ev = await page.evaluate("() => window.__lastClickEpochMs")
    posted = [t for k, t in _POSTED[s.client_id][n:] if k == button.lower()]
    samples.append((button, t_eff - t0, None if ev is None else max(0.0, t_eff - ev / 1000.0),
                    max(0.0, t_eff - posted[0]) if posted else None))
    print(f"[load] {s.client_id} {button}: " + " / ".join("-" if x is None else f"{x:.2f} s" for x in samples[-1][1:]),
          file=sys.__stdout__, flush=True)


def _went_on(s, t_ref):
    """The tab's run moved on from t_ref (s), or played to its end."""
    return s.sim_t > t_ref or s.live.sim.done


async def _all_went_on(sessions, refs, what):
    await asyncio.gather(*(async_wait_for(lambda s=s, t=t: _went_on(s, t), PROGRESS_WAIT_S, interval=0.05,
                                          what=f"tab {i}'s run {what} (it was at t = {t:.1f} s)")
                           for i, (s, t) in enumerate(zip(sessions, refs))))


async def _rounds(page, s, samples, k_rng):
    await asyncio.sleep(k_rng)           # stagger the 20 "users" a little
    if s.live.sim.done:                  # played to its end while other tabs waited: from the start again
        await row(page, "Run").get_by_role("button", name="Reset", exact=True).click(timeout=300_000)
        await async_wait_for(lambda: s.sim_k == 0, PROGRESS_WAIT_S, what=f"{s.client_id} reset")
        await row(page, "Run").get_by_role("button", name="Play", exact=True).click(timeout=300_000)
        await async_wait_for(lambda: s.playing and s.sim_k > 0, PROGRESS_WAIT_S, what=f"{s.client_id} replay")
    for _ in range(ROUNDS):
        await _timed_click(page, s, "Pause", lambda: not s.playing, f"{s.client_id} pause", samples)
        k0 = s.sim_k
        await _timed_click(page, s, "Step", lambda: s.sim_k == k0 + 1, f"{s.client_id} step", samples)
        await _timed_click(page, s, "Play", lambda: s.playing, f"{s.client_id} play", samples)
        await asyncio.sleep(0.5)


async def _main(designer, out, samples, tmp_path, t_start):
    async with async_api.async_playwright() as pw:
        browser = await pw.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        pages, sessions, designs = [], [], []
        t_open = time.monotonic()
        # open in sequence (nothing plays yet, so the software renderer keeps up); each tab gets its own
        # design through its own panel
        for i in range(N_SESSIONS):
            page, s = await async_open_page(browser, designer, VIEWPORT)
            if i >= LOAD_RENDERING:
                assert any(await page.evaluate(LOSE_WEBGL_JS))
            _record_posts(s)
            await page.get_by_role("tab", name="Parameters").click()
            await _set_text(page, "R: increment weight", str(10 + i))
            await page.get_by_role("tab", name="Presets").click()
            await _set_text(page, "Name", _name(i))
            await async_wait_for(lambda: s.preset.name == _name(i) and s.preset.mpc.R == 10 + i, 60,
                                 what=f"the design of tab {i}")
            pages.append(page)
            sessions.append(s)
            designs.append(s.preset_json())
            print(f"[load] tab {i} open, {time.monotonic() - t_open:.1f} s", file=sys.__stdout__, flush=True)
        out["open_s"] = round(time.monotonic() - t_open, 1)
        assert len({s.client_id for s in sessions}) == N_SESSIONS
        assert len(designer.sessions) >= N_SESSIONS

        # no cross-talk in the pages: each shows its own name only (title + Name box), none of the others'
        # (checked before the runs start: Playwright's driver slows down as the 20 message streams go on)
        for i, page in enumerate(pages):
            # the server already holds the name; the page shows it once the update message is applied
            # (the last tab opened has had the least time: CI once read it before the title changed)
            await page.wait_for_function("(n) => document.body.innerText.includes(n)", arg=_name(i),
                                         timeout=120_000, polling=200)
            text = await asyncio.wait_for(page.evaluate("() => document.body.innerText"), 120)
            shown = set(re.findall(r"Load-\d\d", text))
            assert _name(i) in shown and shown <= {_name(i)}, (i, shown)
            assert await row(page, "Name").locator("input").first.input_value(timeout=120_000) == _name(i)
        _log("pages checked")
        # every tab presses Play at about the same time (timed too): each run starts, then moves on from
        # where it was when its own click landed
        landed: dict[int, float] = {}

        async def play(p, s):
            def started():
                if s.playing and s.client_id not in landed:
                    landed[s.client_id] = s.sim_t
                return s.playing
            await _timed_click(p, s, "Play", started, f"{s.client_id} play", samples)
        await asyncio.gather(*(play(p, s) for p, s in zip(pages, sessions)))
        await _all_went_on(sessions, [landed[s.client_id] for s in sessions], "to go on after Play")
        t1, w1 = [s.sim_t for s in sessions], time.monotonic()
        await asyncio.sleep(2.0)
        rate = [(s.sim_t - a) / (time.monotonic() - w1) for s, a in zip(sessions, t1)]   # simulated s per wall s
        out["sim_speed_all_playing_min_mean"] = [round(min(rate), 2), round(sum(rate) / len(rate), 2)]

        # concurrent clicking in every tab
        t_conc = time.monotonic()
        await asyncio.gather(*(_rounds(p, s, samples, 0.1 * i) for i, (p, s) in enumerate(zip(pages, sessions))))
        out["concurrent_s"] = round(time.monotonic() - t_conc, 1)
        _figures(out, samples, t_start, tmp_path)          # the figures, before the checks below

        # still progressing after the clicks (each ended on Play)
        _log("rounds done")
        await _all_went_on(sessions, [s.sim_t for s in sessions], "to go on after the clicks")

        # no cross-talk: each design is its own and untouched by the other tabs' edits
        for i, s in enumerate(sessions):
            assert s.preset_json() == designs[i], f"tab {i}'s design changed"
            d = json.loads(s.preset_json())
            assert d["name"] == _name(i) and d["mpc"]["R"] == 10 + i
        assert len(set(designs)) == N_SESSIONS
        for s in sessions:
            assert not s.errors, s.errors
        try:
            await asyncio.wait_for(browser.close(), 120)
        except asyncio.TimeoutError:     # the driver is still draining; the context manager ends it
            pass


def test_twenty_sessions_concurrently(tmp_path):
    from app.gui import serve
    if not os.path.exists(CHROMIUM):
        pytest.skip("no /usr/bin/chromium")
    # a run long enough that none ends in a normal run of the test (600 s), short enough that each tab's
    # predicted run (re-simulated after every edit) stays cheap; a tab whose run ended while others waited
    # still counts as having gone on, and starts again (Reset, Play) before its clicks
    P = json.loads((Path(__file__).resolve().parents[1] / "presets" / "paper-section-vi.json").read_text())
    P["duration"] = 600.0
    preset = tmp_path / "long.json"
    preset.write_text(json.dumps(P))
    d = serve(str(preset), port=0, block=False)
    out: dict = {"sessions": N_SESSIONS, "viewport": VIEWPORT, "rounds": ROUNDS, "tabs_drawing_3d": min(LOAD_RENDERING, N_SESSIONS)}
    t0 = time.monotonic()
    samples: list = []
    try:
        asyncio.run(_main(d, out, samples, tmp_path, t0))
    finally:
        d.stop()
    _figures(out, samples, t0, tmp_path)
    assert len(samples) == N_SESSIONS * (ROUNDS * 3 + 1)
    assert out["event_samples"] >= 0.9 * len(samples)      # the page's click probe saw the clicks


def _figures(out, samples, t0, tmp_path):
    if not samples:
        return
    e2e = [x[1] for x in samples]
    evt = [x[2] for x in samples if x[2] is not None]
    srv = [x[3] for x in samples if x[3] is not None]
    out.update({
        "samples": len(samples), "event_samples": len(evt),
        "click_to_effect_p50_s": round(percentile(e2e, 50), 3), "click_to_effect_p95_s": round(percentile(e2e, 95), 3),
        "click_to_effect_max_s": round(max(e2e), 3),
        "event_to_effect_p50_s": round(percentile(evt, 50), 3), "event_to_effect_p95_s": round(percentile(evt, 95), 3),
        "event_to_effect_max_s": round(max(evt), 3),
        "callback_to_effect_p95_s": round(percentile(srv, 95), 3), "callback_to_effect_max_s": round(max(srv), 3),
        "by_button_p95_s": {b: round(percentile([x[1] for x in samples if x[0] == b], 95), 3)
                            for b in ("Pause", "Step", "Play")},
        "test_s": round(time.monotonic() - t0, 1)})
    path = os.environ.get("LOAD_OUT") or str(tmp_path / "load.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print(f"\n[load] figures written to {path}\n[load] {json.dumps(out)}", file=sys.__stdout__, flush=True)


# ------------------------------------------------------------------------------------------ tab lifecycle

def _own_threads():
    """Threads of the sessions and the server (not the reused thread pools, not Playwright's asyncio helpers)."""
    import threading
    return sorted(t.name for t in threading.enumerate()
                  if not t.name.startswith(("ThreadPoolExecutor", "asyncio")) and t.is_alive())


def test_closing_a_tab_frees_its_session_and_reload_gets_a_fresh_one():
    # guards: Designer._on_disconnect (pop + Session.close: worker and predictor threads end)
    import threading
    from playwright.sync_api import sync_playwright

    from app.gui import serve
    from browser_util import click_run, goto_tab, open_page, wait_for
    if not os.path.exists(CHROMIUM):
        pytest.skip("no /usr/bin/chromium")
    d = serve(port=0, block=False)
    try:
        wait_for(lambda: not any(t.name == "kernel-warm-up" for t in threading.enumerate()), 120,
                 what="the kernel warm-up")
        base = _own_threads()
        default = d.preset.to_json()
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
            page, s1 = open_page(b, d)
            assert f"session-{s1.client_id}" in _own_threads() and f"predict-{s1.client_id}" in _own_threads()
            # change the design and run
            goto_tab(page, "Graph")
            row(page, "Topology").get_by_role("button", name="Star", exact=True).click()
            wait_for(lambda: list(s1.preset.graph.B) == [1] * 5, 30, what="the star topology")
            click_run(page, "Play")
            wait_for(lambda: s1.sim_t > 0.5, 60, what="tab 1 to run")
            # reload: the old session is freed, the new one is fresh and works
            page.reload()
            page.get_by_role("tab", name="Design").wait_for()
            wait_for(lambda: s1.closed and not s1.worker.is_alive() and not s1.predictor.thread.is_alive(), 30,
                     what="the old session to stop")
            assert s1.client_id not in d.sessions
            s2 = wait_for(lambda: len(d.sessions) == 1 and next(iter(d.sessions.values())), 60,
                          what="the reloaded tab's session")
            assert s2.client_id != s1.client_id and s2 is not s1
            assert s2.sim_k == 0 and not s2.playing and s2.preset_json() == default
            click_run(page, "Play")
            wait_for(lambda: s2.sim_t > 0.5, 60, what="Play in the reloaded tab")
            # open and close tabs a few times: nothing accumulates
            for _ in range(3):
                p, s = open_page(b, d)
                click_run(p, "Play")
                wait_for(lambda: s.sim_k > 0, 60, what="a short-lived tab to run")
                p.context.close()
                wait_for(lambda: s.closed and not s.worker.is_alive() and not s.predictor.thread.is_alive()
                         and s.client_id not in d.sessions, 30, what="the closed tab's session to stop")
            # closing the last tab: no session, no client, back to the threads we started with
            page.context.close()
            wait_for(lambda: not d.sessions and not d.server.get_clients(), 30, what="no sessions left")
            wait_for(lambda: _own_threads() == base, 30, what=f"threads back to {base} (now {_own_threads()})")
            b.close()
    finally:
        d.stop()


# ------------------------------------------------------------------------------------------ typed fields

def test_a_pending_typed_value_is_not_overwritten_by_another_fields_edit():
    # guards: Session._refresh_widgets skips boxes whose typed value is still pending (found by the load
    # test: a tab typed R, then Name within the typing pause; applying R refreshed the Name box from the
    # old design, so the box went back to 'Paper, Section VI' while the design took the typed name)
    import types

    import viser

    from app.gui import Session
    from app.gui import intents as it
    from test_gui_session import FakeClient

    import core
    preset = core.read_preset(Path(__file__).resolve().parents[1] / "presets" / "paper-section-vi.json")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    s = Session(types.SimpleNamespace(server=server), FakeClient(server), preset)
    try:
        name_box = s.views.panels.presets.name
        s.post(it.SetParam("mpc.R", "12", typed=True))
        time.sleep(0.3)
        name_box.value = "Typed name"            # what the browser's box holds (client=None: no event)
        s.post(it.SetParam("name", "Typed name", typed=True))
        end = time.monotonic() + 10
        while s.preset.mpc.R != 12 and time.monotonic() < end:    # R applied, Name still pending
            time.sleep(0.01)
        assert s.preset.mpc.R == 12
        if s.preset.name != "Typed name":
            assert name_box.value == "Typed name", "the pending Name was overwritten by the R edit"
        while s.preset.name != "Typed name" and time.monotonic() < end:
            time.sleep(0.01)
        s.wait_idle()
        assert s.preset.name == "Typed name" and name_box.value == "Typed name"
        assert s.views.panels.params.widgets["mpc.R"].value == "12"
    finally:
        s.close()
        server.stop()
