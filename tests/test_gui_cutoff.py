"""The page's status line and Analysis on a follower cut off from the leader (issue 22 / issue 23 item 5): the
cut-off followers are named as the summary names them, and the run never reads as settled while they are
cut off (their consensus errors read near zero because nobody they hear reaches the leader)."""
from __future__ import annotations

import time
import types

import numpy as np
import pytest
from conftest import PRESETS

from app.gui import intents as it
from app.gui.live import LiveRun
from core import load_preset, read_preset
from core.metrics import consensus_error, largest_error
from core.simulate import simulate

TREE_FAILURE = PRESETS / "tree-failure.json"


def test_live_run_never_settles_while_a_follower_is_cut_off():
    sc = load_preset(TREE_FAILURE)              # R2 fails at 20 s: R4, R5 lose every path to the leader
    live = LiveRun(sc)
    settled_before = None
    while live.sim.t < 30.0 - 1e-9:
        live.step()
        if abs(live.sim.t - 19.9) < 1e-9:
            settled_before = live.settling_time()
    assert settled_before is not None            # the tree had settled before the failure
    assert live.cut_off_now and live.settling_time() is None
    failed = live.sim.scenario.failed
    assert failed is not None and failed.tolist() == [False, True, False, False, False]
    e1, e2 = live.sim.errors
    assert live.consensus_now == float(largest_error(e1[~failed], e2[~failed]))   # R2's frozen errors left out
    whole = simulate(sc, duration=30.0)
    assert live.consensus_now == pytest.approx(float(consensus_error(whole)[-1]), abs=1e-12)


class _Client:
    def __init__(self, server):
        self.scene, self.gui, self.client_id = server.scene, server.gui, 0
        self.camera = types.SimpleNamespace(image_width=1280, image_height=800, fov=0.5, position=(0, 0, 1),
                                            look_at=(0, 0, 0), up_direction=(0, 0, 1), wxyz=(1, 0, 0, 0))
        self._server = server

    def add_notification(self, *a, **kw):
        pass

    def send_file_download(self, *a, **kw):
        pass

    def atomic(self):
        return self._server.atomic()


def test_status_line_names_the_cut_off_followers_and_analysis_says_not_settled():
    import viser

    from app.gui import Session
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    s = Session(types.SimpleNamespace(server=server), _Client(server), read_preset(TREE_FAILURE))
    try:
        s.post(it.SetSpeed("max"))
        s.post(it.Play())
        end = time.monotonic() + 120
        while s.sim_t < 25.0 and time.monotonic() < end:
            time.sleep(0.05)
        s.post(it.Pause())
        assert s.wait_idle() and s.sim_t >= 25.0
        end = time.monotonic() + 10
        text = ""
        while time.monotonic() < end:
            status = s.views.panels.run.status.content.replace("\\", "")
            so_far = s.views.panels.analysis.run_so_far.content
            text = status + so_far
            if "R4, R5 cut off from the leader since 20.0 s" in status and "on): not yet" in so_far:
                break
            time.sleep(0.05)
        assert "R4, R5 cut off from the leader since 20.0 s" in text, text
        assert "settling time (all errors < 1e-2 from then on): not yet" in text, text
        assert np.all(np.isfinite(s.sim.history("v")))
    finally:
        s.close()
        server.stop()
