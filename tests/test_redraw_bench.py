"""The drag -> redraw figure (issue 25 item 2): what a session records and what the bench prints."""
from __future__ import annotations

import time
import types

import pytest
from conftest import PRESETS

import core
from app.gui import intents as it
from app.bench.redraw import CORES_TARGET, KBS_TARGET, redraw_table


def test_a_drag_end_is_timed_from_its_message_to_the_first_prediction_drawn_after_it(monkeypatch):
    import viser
    from test_gui_session import FakeClient

    from app.gui import Session
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    s = Session(types.SimpleNamespace(server=server), FakeClient(server),
                core.read_preset(PRESETS / "paper-section-vi.json"))
    try:
        s.post(it.Step())
        s.wait_idle()
        end = time.monotonic() + 120
        while s.pred_gen_drawn < s.pred_gen_requested:
            assert time.monotonic() < end
            time.sleep(0.02)
        assert list(s.redraws) == []                       # no drag yet: nothing timed
        t0 = time.perf_counter()
        s.post(it.SlotDrag(0, "end", (0.1, 0.4), t0))
        s.wait_idle()
        gen = s.pred_gen_requested
        while s.pred_gen_drawn < gen:
            assert time.monotonic() < end
            time.sleep(0.005)
        t1 = time.perf_counter()
        assert len(s.redraws) == 1 and 0.0 < s.redraws[0] <= t1 - t0
        g = s.pred_gen_requested
        from app.gui import designing
        monkeypatch.setattr(designing, "PRED_DRAG_INTERVAL", 1e9)          # so that the move comes "soon after"
        s.post(it.SlotDrag(0, "move", (0.2, 0.4), time.perf_counter()))    # soon after: asks for no prediction
        s.wait_idle()
        time.sleep(0.2)
        assert s.pred_gen_requested == g and len(s.redraws) == 1 and not s._redraw_wait
    finally:
        s.close()
        server.stop()


def _row(n, p95, cores, kbs):
    return {"sessions": n, "dragging": 1, "seconds": 10.0, "server_cores": cores * n, "cores_per_session": cores,
            "kB_s_per_dragging_session": kbs, "redraws": 40, "redraw_p50_s": p95 / 2, "redraw_p95_s": p95,
            "redraw_target_s": {1: 0.05, 15: 0.1}.get(n), "load_1min": [0.5, 0.7]}


def test_the_table_puts_each_figure_beside_its_target():
    out = redraw_table([_row(1, 0.04, 0.02, 200.0), _row(15, 0.12, 0.01, 100.0)])
    lines = out.splitlines()
    one, fifteen, target = lines[3].split(), lines[4].split(), lines[5]
    assert one[:3] == ["1", "1", "40"] and one[4:9] == ["0.04", "yes", "0.02", "yes", "200"] and one[9] == "NO"
    assert fifteen[4:10] == ["0.12", "NO", "0.01", "yes", "100", "yes"]
    assert "<= 0.05 (1), <= 0.1 (15)" in target and f"<= {CORES_TARGET:g}" in target and f"<= {KBS_TARGET:g}" in target


@pytest.mark.slow
def test_bench_redraw_prints_the_table(tmp_path):
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-m", "app.cli", "bench", "--redraw", "1", "--seconds", "4", "--warm-up", "2"],
                       capture_output=True, text=True, timeout=600, cwd=PRESETS.parent)
    assert p.returncode == 0, p.stderr[-3000:]
    row = next(ln for ln in p.stdout.splitlines() if ln.startswith("1 ")).split()
    assert int(row[2]) > 0 and 0 < float(row[4]) < 60 and row[5] in ("yes", "NO")
