"""Load test: LOAD_SESSIONS (default 20) sessions on ONE designer, each with its own design and its own running
simulation, all clicked concurrently; and the tab lifecycle and typed fields in a real browser.

The 20 "tabs" are protocol clients (app.page_client.Student: viser's websocket protocol, as a page speaks
it; viser-notes S1), not Chromium pages: nothing here needs a browser to draw, and 20 software-rendered
pages on a 2-core machine made the test slow and flaky (a click once took ~10 min to land). Drawing in the
browser is covered by tests/test_browser*.py and tests/test_soak.py.

Guards the per-tab isolation of app.gui (every Session builds its scene and panel with client.scene /
client.gui and owns its Preset): if a session wrote to the shared server.gui / server.scene or shared a
design, the names, R values and run states checked below would leak between sessions and the test fails.
What each client received is checked (its title, its boxes, its status line), and the sessions' own state.
Reports the latency from a client's click (Pause / Step / Play) to the server-side effect, and to the
status line that shows it, in $LOAD_OUT (default <tmp>/load.json); how fast sessions answer is measured by
`formation-designer bench --classroom`, so the latencies are reported, not bounded.

    python -m pytest -q -s tests/test_load.py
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

from app.classroom import page_client as pc
from browser_util import ARGS, CHROMIUM, percentile, row

N_SESSIONS = int(os.environ.get("LOAD_SESSIONS", "20"))
ROUNDS = int(os.environ.get("LOAD_ROUNDS", "1"))
# Budgets for a loaded 2-core machine (other jobs beside this one): generous for anything to happen, as
# what is asserted is behaviour, each session judged on its own: its Play starts its own run, that run goes
# on (relative to where it was when its click landed, however long another session waited), its design
# stays its own.
WAIT_S = 300.0
R_LABEL, NAME_LABEL = "R: increment weight", "Name"


def _log(msg):
    print(f"[load] {msg}", file=sys.__stdout__, flush=True)


def _name(i):
    return f"Load-{i:02d}"


def _box(st: pc.Student, label: str) -> tuple[str, dict]:
    """(message type, creation message) of the client's text box of that label."""
    return next((k, m) for (k, lab), m in st.handles.items() if lab == label)


def _title(st: pc.Student) -> str:
    """The client's title as text (the markdown's escapes removed: 'Load\\-00' is 'Load-00')."""
    return st.title.replace("\\", "")


def _shown(st: pc.Student, label: str):
    """The value the client's box of that label shows (its creation value, or the last update it received)."""
    _, m = _box(st, label)
    return m.get("value", m["props"].get("value"))


async def _until(pred, what: str, timeout: float = WAIT_S, interval: float = 0.02) -> float:
    """Wait until pred() holds; the perf_counter s at which it did."""
    end = time.perf_counter() + timeout
    while not pred():
        if time.perf_counter() > end:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        await asyncio.sleep(interval)
    return time.perf_counter()


def _went_on(s, t_ref):
    """The session's run moved on from t_ref (s), or played to its end."""
    return s.sim_t > t_ref or s.live.sim.done


async def _timed_click(st, s, button, effect, samples):
    """Click a Run button in client st (session s), wait for the session's effect(); note (button, click ->
    effect s, click -> status line s)."""
    n = len(st.statuses)
    t0 = time.perf_counter()
    await st.click(button)
    t_eff = await _until(effect, f"session {s.client_id}: {button}")
    want = {"Pause": "paused", "Play": "running"}.get(button)
    t_seen = None
    if want:          # the client's status line says so too (Step: paused at the next sample)
        t_seen = await st.wait_for(lambda: any(x.state.startswith(want) for x in st.statuses[n:]), WAIT_S,
                                   f"the status line after {button}")
    samples.append((button, t_eff - t0, None if t_seen is None else t_seen - t0))


async def _rounds(st, s, samples, delay):
    await asyncio.sleep(delay)           # stagger the "users" a little
    if s.live.sim.done:                  # played to its end while other sessions waited: from the start again
        await st.click("Reset")
        await _until(lambda: s.sim_k == 0, f"{s.client_id} reset")
        await st.click("Play")
        await _until(lambda: s.playing and s.sim_k > 0, f"{s.client_id} replay")
    for _ in range(ROUNDS):
        await _timed_click(st, s, "Pause", lambda: not s.playing, samples)
        k0 = s.sim_k
        await _timed_click(st, s, "Step", lambda: s.sim_k == k0 + 1, samples)
        await _timed_click(st, s, "Play", lambda: s.playing, samples)
        await asyncio.sleep(0.5)


async def _main(designer, out, samples):
    url = f"ws://127.0.0.1:{designer.port}"
    clients, sessions, designs, r_first, name_first = [], [], [], [], []
    t_open = time.monotonic()
    try:
        # open in sequence; each client gives its session a design of its own through its own panel
        for i in range(N_SESSIONS):
            before = set(designer.sessions)
            st = pc.Student(url, i)
            await st.connect(WAIT_S)
            s = designer.sessions[next(iter(await _new_session(designer, before)))]
            r_first.append(str(_shown(st, R_LABEL)))
            name_first.append(str(_shown(st, NAME_LABEL)))
            for label, value in ((R_LABEL, str(10 + i)), (NAME_LABEL, _name(i))):
                await st.set_value(_box(st, label)[0], label, value)
            await _until(lambda s=s, i=i: s.preset.name == _name(i) and s.preset.mpc.R == 10 + i,
                         f"the design of session {i}")
            clients.append(st)
            sessions.append(s)
            designs.append(s.preset_json())
        out["open_s"] = round(time.monotonic() - t_open, 1)
        assert len({s.client_id for s in sessions}) == N_SESSIONS

        # no cross-talk in what each client received: its own name in its title and Name box, no other's
        for i, st in enumerate(clients):
            await st.wait_for(lambda st=st, i=i: _name(i) in _title(st), WAIT_S, f"client {i}'s title")
            assert set(re.findall(r"Load-\d\d", _title(st))) == {_name(i)}, (i, st.title)
            assert str(_shown(st, NAME_LABEL)) in (name_first[i], _name(i)), (i, _shown(st, NAME_LABEL))
            assert str(_shown(st, R_LABEL)) in (r_first[i], str(10 + i)), (i, _shown(st, R_LABEL))   # no other's R
        _log(f"{N_SESSIONS} sessions open in {out['open_s']} s, designs checked")

        # every client presses Play at about the same time: each run starts, then goes on from where it was
        # when its own click landed
        landed: dict[int, float] = {}

        async def play(st, s):
            def started():
                if s.playing and s.client_id not in landed:
                    landed[s.client_id] = s.sim_t
                return s.playing
            await _timed_click(st, s, "Play", started, samples)
        await asyncio.gather(*(play(st, s) for st, s in zip(clients, sessions)))
        await asyncio.gather(*(_until(lambda s=s: _went_on(s, landed[s.client_id]), f"{s.client_id}'s run to go on")
                               for s in sessions))
        t1, w1 = [s.sim_t for s in sessions], time.monotonic()
        await asyncio.sleep(2.0)
        rate = [(s.sim_t - a) / (time.monotonic() - w1) for s, a in zip(sessions, t1)]   # simulated s per wall s
        out["sim_speed_all_playing_min_mean"] = [round(min(rate), 2), round(sum(rate) / len(rate), 2)]

        # concurrent clicking in every session
        t_conc = time.monotonic()
        await asyncio.gather(*(_rounds(st, s, samples, 0.1 * i) for i, (st, s) in enumerate(zip(clients, sessions))))
        out["concurrent_s"] = round(time.monotonic() - t_conc, 1)

        # still progressing after the clicks (each ended on Play), in the session and on the client's status line
        refs = [(s.sim_t, st.status.t if st.status else 0.0) for st, s in zip(clients, sessions)]
        for (t_s, t_c), st, s in zip(refs, clients, sessions):
            await _until(lambda s=s, t_s=t_s: _went_on(s, t_s), f"{s.client_id}'s run to go on after the clicks")
            await st.wait_for(lambda st=st, s=s, t_c=t_c: st.status.t > t_c or s.live.sim.done, WAIT_S,
                              "the status line to go on")

        # no cross-talk: each design is its own and untouched by the other sessions' edits
        for i, s in enumerate(sessions):
            assert s.preset_json() == designs[i], f"session {i}'s design changed"
            d = json.loads(s.preset_json())
            assert d["name"] == _name(i) and d["mpc"]["R"] == 10 + i
            assert not s.errors, s.errors
        assert len(set(designs)) == N_SESSIONS
        for i, st in enumerate(clients):
            assert set(re.findall(r"Load-\d\d", _title(st))) == {_name(i)}, (i, st.title)
            assert st.closed is None, st.closed
    finally:
        await asyncio.gather(*(st.close() for st in clients), return_exceptions=True)


async def _new_session(designer, before, timeout=WAIT_S):
    await _until(lambda: set(designer.sessions) - before, "the new session", timeout)
    return set(designer.sessions) - before


@pytest.mark.slow
def test_twenty_sessions_concurrently(tmp_path):
    from app.gui import serve
    # a run long enough that none ends in a normal run of the test (600 s), short enough that each session's
    # predicted run (re-simulated after every edit) stays cheap; a run that ended while others waited still
    # counts as having gone on, and starts again (Reset, Play) before its clicks
    P = json.loads((Path(__file__).resolve().parents[1] / "presets" / "paper-section-vi.json").read_text())
    P["duration"] = 600.0
    preset = tmp_path / "long.json"
    preset.write_text(json.dumps(P))
    d = serve(str(preset), port=0, block=False)
    out: dict = {"sessions": N_SESSIONS, "rounds": ROUNDS, "clients": "protocol (app.page_client)"}
    t0 = time.monotonic()
    samples: list = []
    try:
        asyncio.run(_main(d, out, samples))
    finally:
        d.stop()
        _figures(out, samples, t0, tmp_path)
    assert len(samples) == N_SESSIONS * (ROUNDS * 3 + 1)
    assert all(x[1] >= 0 for x in samples)
    # every Pause and Play was shown on its client's status line
    assert all(x[2] is not None for x in samples if x[0] != "Step")


def _figures(out, samples, t0, tmp_path):
    if not samples:
        return
    eff = [x[1] for x in samples]
    seen = [x[2] for x in samples if x[2] is not None]
    out.update({
        "samples": len(samples), "status_samples": len(seen),
        "click_to_effect_p50_s": round(percentile(eff, 50), 3), "click_to_effect_p95_s": round(percentile(eff, 95), 3),
        "click_to_effect_max_s": round(max(eff), 3),
        **({"click_to_status_p95_s": round(percentile(seen, 95), 3), "click_to_status_max_s": round(max(seen), 3)}
           if seen else {}),
        "by_button_p95_s": {b: round(percentile([x[1] for x in samples if x[0] == b], 95), 3)
                            for b in ("Pause", "Step", "Play") if any(x[0] == b for x in samples)},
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


@pytest.mark.browser
def test_closing_a_tab_frees_its_session_and_reload_gets_a_fresh_one():
    # guards: Designer._on_disconnect (pop + Session.close: worker and predictor threads end)
    import threading
    from playwright.sync_api import sync_playwright

    pytest.importorskip("playwright")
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
