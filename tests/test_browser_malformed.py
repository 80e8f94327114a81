"""Every malformed preset of tests/malformed.py, uploaded through the real 'Load JSON file' button.

Each upload must give a red 'Refused: <file>' notification that names the problem, leave the design
byte-identical and keep the session alive; none may crash or hang the session. Added here: the limits
that only the browser has (too many followers, too many steps, a file over the upload limit).

Guards app.gui's upload path (design_edits.parse_upload: size limit, then core.parse_preset plus the browser
limits, all errors caught and shown): without the size check the over-limit files are parsed (their
notification then lacks 'upload limit'), without the browser limits the 61-follower or 20 010-step
presets would be loaded (design changed), and an uncaught error would leave no notification.

    python -m pytest -q -s tests/test_browser_malformed.py                   # a varied subset (~50 cases)
    MALFORMED_ALL=1 python -m pytest -q -s tests/test_browser_malformed.py   # every case of the corpus
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import pytest

from browser_util import (clear_notifications, click_run, close_notifications, goto_tab, notification,
                          open_page, wait_for)

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")

ROOT = Path(__file__).resolve().parents[1]
# all 278 cases take ~2.5 min here (the multi-MB files dominate); by default a varied subset of ~50
ALL = os.environ.get("MALFORMED_ALL", "0") != "0"
# also found in the page, text and all (the GUI-only cases too)
DOM_IDS = ("json-truncated", "bytes-latin1", "nan-leader-v", "A-not-square", "Nu-greater-than-N",
           "nest-100k-lists", "file-10MB")


def _gui_only_cases():
    """Valid for the engine, refused by the browser's own limits."""
    from core.limits import GUI_MAX_FOLLOWERS, GUI_MAX_STEPS, GUI_MAX_UPLOAD_BYTES
    P = json.loads((ROOT / "presets" / "paper-section-vi.json").read_text())
    M = GUI_MAX_FOLLOWERS + 1
    many = dict(P, followers=[{"pose": [0.2 * i, 0.0, 0.0], "offset": [0.2 * i, -0.5]} for i in range(M)],
                graph={"edges": [[i, i + 1] for i in range(1, M)], "B": [1] + [0] * (M - 1)})
    long = dict(P, duration=(GUI_MAX_STEPS + 10) * P["mpc"]["T"])
    text = json.dumps(P).encode()
    big = text + b" " * (GUI_MAX_UPLOAD_BYTES + 1 - len(text))       # valid JSON, 1 byte over the limit
    return [("gui-too-many-followers", json.dumps(many).encode(),
             f"the browser designer allows at most {GUI_MAX_FOLLOWERS}"),
            ("gui-too-many-steps", json.dumps(long).encode(), f"the browser designer allows at most {GUI_MAX_STEPS}"),
            ("gui-file-over-upload-limit", big, "larger than the upload limit")]


def _cases():
    try:
        import malformed
    except ImportError:
        pytest.skip("tests/malformed.py (the malformed-preset corpus) is not there yet")
    from core.limits import GUI_MAX_UPLOAD_BYTES
    base = malformed.corpus() if ALL else (malformed.browser_subset() if hasattr(malformed, "browser_subset")
                                          else malformed.corpus()[::6])
    out = []
    for cid, raw, exp in base:
        if len(raw) > GUI_MAX_UPLOAD_BYTES:     # refused by size before it is parsed
            exp = "larger than the upload limit"
        out.append((cid, raw, exp))
    return out + _gui_only_cases()


def test_every_malformed_upload_is_refused_cleanly(browser, designer, tmp_path):
    cases = _cases()
    assert len(cases) >= 30
    page, s = open_page(browser, designer)
    try:
        goto_tab(page, "Presets")
        file_input = page.locator(f"[id='{s.views.panels.presets.upload_input_id}']")
        before = s.preset_json()
        times, failures = [], []
        # a few cases first, one of each kind, also checked in the page: the notification is shown and
        # names the problem (refusals stay until closed and the client queues more than a few)
        dom_ids = {c[0] for c in cases if c[0].startswith("gui-")} | set(DOM_IDS)
        order = [c for c in cases if c[0] in dom_ids] + [c for c in cases if c[0] not in dom_ids]
        dom_checked = 0
        t_all = time.monotonic()
        for n, (cid, raw, expected) in enumerate(order):
            name = f"{cid}.json"
            dom_check = cid in dom_ids
            if dom_check:
                clear_notifications(page)
            k = len(s.notifications)
            t0 = time.monotonic()
            file_input.set_input_files(files=[{"name": name, "mimeType": "application/json", "buffer": raw}])
            wait_for(lambda: len(s.notifications) > k, 120, interval=0.01, what=f"the notification for {cid}")
            times.append(time.monotonic() - t0)
            title, body = s.notifications[k]
            if title != f"Refused: {name}" or expected not in body:
                failures.append((cid, title, expected, body[:300]))
            if dom_check:
                note = notification(page, f"Refused: {name}").first
                note.wait_for(timeout=60000)
                txt = note.inner_text()
                assert expected in txt and "design is unchanged" in txt, (cid, txt)
                dom_checked += 1
            elif n % 5 == 4:
                close_notifications(page)
            s.wait_idle()
            if s.preset_json() != before:          # byte-identical after every refusal
                failures.append((cid, "DESIGN CHANGED"))
                break
        s.wait_idle()
        total = time.monotonic() - t_all
        close_notifications(page)
        assert not failures, failures[:10]
        assert s.preset_json() == before
        # alive and working: a click still has its effect, no internal error was logged
        assert s.worker.is_alive() and s.predictor.thread.is_alive()
        assert s.client_id in designer.sessions
        goto_tab(page, "Design")
        k0 = s.sim_k
        click_run(page, "Step")
        wait_for(lambda: s.sim_k == k0 + 1, 60, what="a step after the uploads")
        assert not s.errors, s.errors
        fig = {"cases": len(cases), "refused_cleanly": len(cases) - len(failures), "dom_checked": dom_checked,
               "over_upload_limit": sum("upload limit" in e for _, _, e in cases),
               "total_s": round(total, 1), "max_case_s": round(max(times), 2),
               "slowest": cases[max(range(len(times)), key=times.__getitem__)][0]}
        print(f"\n[malformed-browser] {json.dumps(fig)}", file=sys.__stdout__, flush=True)
        (tmp_path / "malformed_browser.json").write_text(json.dumps(fig))
    finally:
        page.context.close()
