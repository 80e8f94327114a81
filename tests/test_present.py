"""Predictions from the present (issue 25 item 1): while a run plays, an edit predicts from the live run's
time and state (the record is the past), its first seconds first; the stability curves are computed again
only when what they depend on changes."""
from __future__ import annotations

import copy
import threading
import time
from dataclasses import replace

import numpy as np
import pytest
from conftest import PRESETS

import core
from app.gui import intents as it
from app.gui import predictor as pr
from core import Simulation
from core.present import from_present, run_on

FIELDS = ("t", "poses", "leader", "z", "e1", "e2", "v", "omega")


def _scenario(name):
    return core.load_preset(PRESETS / name)


@pytest.mark.parametrize("name", ["paper-section-vi.json", "paper-lossy.json", "paper-bodies.json",
                                  "tree-failure.json"])
def test_a_run_from_the_present_is_what_the_live_run_then_records(name):
    sc = _scenario(name).with_preset_changes(duration=8.0)
    live = Simulation(sc, history=3000)
    for _ in range(25):
        live.step()
    k, poses = live.k, live.poses.copy()
    res = run_on(from_present(live))
    assert live.k == k and np.array_equal(live.poses, poses)              # the live run is not touched
    ref = copy.deepcopy(live)                                             # the live run itself, going on
    ref.run()
    assert res.t[0] == pytest.approx(k * sc.T) and res.t[-1] == pytest.approx(sc.duration)
    for f in FIELDS:
        a = getattr(res, f)
        assert np.array_equal(a, ref.history(f)[-len(a):]), f
    assert len(res.t) == sc.steps - k + 1


def test_at_most_steps_periods_then_on_to_the_end_is_the_same_run():
    sc = _scenario("paper-section-vi.json")
    live = Simulation(sc, history=3000)
    for _ in range(40):
        live.step()
    part, whole = run_on(from_present(live), 10), run_on(from_present(live))
    assert len(part.t) == 11 and part.t[0] == pytest.approx(4.0) and part.t[-1] == pytest.approx(5.0)
    for f in FIELDS:
        a = getattr(part, f)
        assert np.array_equal(a, getattr(whole, f)[:len(a)]), f


class _Collect:
    def __init__(self):
        self.got, self.cv = [], threading.Condition()

    def __call__(self, gen, res, radii, radii_nu, partial):
        with self.cv:
            self.got.append((gen, res, radii, radii_nu, partial))
            self.cv.notify_all()

    def whole(self, gen, timeout=120.0):
        end = time.monotonic() + timeout
        with self.cv:
            while not any(g == gen and not p for g, *_, p in self.got):
                assert self.cv.wait(max(0.0, end - time.monotonic())), "no prediction"
        return [x for x in self.got if x[0] == gen]


def test_first_seconds_first_then_the_whole_rest_and_the_curves_only_when_the_loop_changes(monkeypatch):
    calls = []

    def counting(sc, values, cancelled=None, field="R"):
        calls.append(field)
        return np.full(len(values), float(sc.R + sc.offsets.sum()))   # shows which design it was made for

    monkeypatch.setattr(pr, "radius_sweep", counting)
    sc = _scenario("paper-section-vi.json")
    live = Simulation(sc, history=3000)
    for _ in range(50):
        live.step()
    got = _Collect()
    p = pr.Predictor(got, lambda gen, e: got(gen, e, None, None, None))
    try:
        out = got.whole(p.request(sc, live))
        assert [x[4] for x in out] == [True, False]                     # the first seconds, then the rest
        first, rest = out[0][1], out[1][1]
        n_first = round(pr.FIRST_S / sc.T)
        assert len(first.t) == n_first + 1 and first.t[0] == pytest.approx(live.t)
        assert np.array_equal(first.poses[0], live.poses) and np.array_equal(first.poses, rest.poses[:n_first + 1])
        assert rest.t[-1] == pytest.approx(sc.duration) and sorted(calls) == ["Nu", "R"]
        radii = out[1][2]

        # a slot drag and a start-pose drag: the same loop, the curves are reused (not computed again)
        moved_offsets = sc.offsets.copy()
        moved_offsets[0] += [0.3, -0.2]
        dragged = replace(sc, offsets=moved_offsets)
        live.reconfigure(dragged)
        out = got.whole(p.request(dragged, live))
        assert len(calls) == 2 and out[-1][2] is radii
        assert not np.array_equal(out[-1][1].poses[-1], rest.poses[-1])    # the new design's run
        out = got.whole(p.request(sc, None))                            # from t = 0, same loop
        assert len(calls) == 2 and out[-1][1].t[0] == 0.0 and out[-1][2] is radii

        # R changes the heading loop: both curves again
        heavier = replace(sc, R=sc.R * 10)
        out = got.whole(p.request(heavier, None))
        assert sorted(calls) == ["Nu", "Nu", "R", "R"] and out[-1][2][0] == pytest.approx(heavier.R + sc.offsets.sum())
        heavy_radii = out[-1][2]

        # R back (a setting toggled, an undo), then again: each loop's curves are kept, none computed again
        out = got.whole(p.request(sc, None))
        assert len(calls) == 4 and out[-1][2] is radii
        out = got.whole(p.request(heavier, None))
        assert len(calls) == 4 and out[-1][2] is heavy_radii

        # only the last CURVES_KEPT loops are kept: the oldest is computed again
        for k in range(pr.CURVES_KEPT):
            got.whole(p.request(replace(sc, R=sc.R * (20 + k)), None))
        assert len(calls) == 4 + 2 * pr.CURVES_KEPT
        out = got.whole(p.request(sc, None))
        assert len(calls) == 6 + 2 * pr.CURVES_KEPT and out[-1][2] is not radii
        assert np.array_equal(out[-1][2], radii)
    finally:
        p.close()


def test_session_predicts_from_the_present_then_from_zero_after_reset():
    import types

    import viser
    from test_gui_session import FakeClient

    from app.gui import Session
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    s = Session(types.SimpleNamespace(server=server), FakeClient(server), core.read_preset(PRESETS /
                                                                                          "paper-section-vi.json"))

    def drawn(before=None, timeout=120.0):
        """The whole prediction of the newest request (a preview draws lines only: pred_result stays)."""
        end = time.monotonic() + timeout
        while not (s.pred_gen_drawn == s.pred_gen_requested and s.pred_result is not before):
            assert time.monotonic() < end, "no prediction drawn"
            time.sleep(0.02)
        return s.pred_result

    try:
        zero = drawn()
        assert zero.t[0] == 0.0
        s.post(it.SetSpeed("max"))
        s.post(it.Play())
        end = time.monotonic() + 120
        while s.sim_k < 60:
            assert time.monotonic() < end
            time.sleep(0.02)
        s.post(it.Pause())
        s.wait_idle()
        k = s.sim_k
        s.post(it.SlotDrag(0, "end", (0.1, 0.4), time.perf_counter()))
        s.wait_idle()
        pred = drawn(zero)
        assert s.sim_k == k and pred.t[0] == pytest.approx(s.sim_t)
        assert np.array_equal(pred.poses[0], s.sim.history("poses")[-1])        # the live record's present
        assert np.allclose(pred.scenario.offsets[0], [0.1, 0.4])
        s.post(it.Play())                                                      # the live run goes on: as predicted
        end = time.monotonic() + 120
        while s.playing or not s.sim.done:
            assert time.monotonic() < end
            time.sleep(0.05)
        s.wait_idle()
        rec = s.sim.history("poses")
        assert np.array_equal(rec[-len(pred.t):], pred.poses)
        s.post(it.Reset())
        s.wait_idle()
        assert drawn(pred).t[0] == 0.0
        assert not s.errors, s.errors
    finally:
        s.close()
        server.stop()
