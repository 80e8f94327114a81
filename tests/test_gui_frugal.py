"""What a playing tab costs the server (issue 11): trails frozen in pieces, a frame of a formation that holds
its shape in a handful of messages, run figures kept sample by sample, the analysis reused while only the
pattern moves, predictions in worker processes where only the newest request runs."""
from __future__ import annotations

import collections
import contextlib
import io
import time

import numpy as np
import pytest

import core
from app.gui import design_edits as gd
from app.gui import live as live_mod
from app.gui import scene as scene_mod
from app.gui import trails as trails_mod


@pytest.fixture(scope="module")
def paper():
    return core.Scenario.from_preset(core.read_preset(gd.DEFAULT_PRESET))


@pytest.fixture()
def server():
    import viser
    with contextlib.redirect_stdout(io.StringIO()):
        srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    with contextlib.redirect_stdout(io.StringIO()):
        srv.stop()


@contextlib.contextmanager
def sent():
    """Count the messages the server queues (to any tab) meanwhile: {(type, node name): n}."""
    from viser.infra import _infra
    count: collections.Counter = collections.Counter()
    orig = _infra.WebsockMessageHandler.queue_message

    def q(self, m):
        count[(type(m).__name__, getattr(m, "name", None))] += 1
        return orig(self, m)
    _infra.WebsockMessageHandler.queue_message = q
    try:
        yield count
    finally:
        _infra.WebsockMessageHandler.queue_message = orig


def _view(server, sc):
    v = scene_mod.SceneView(server.scene, lambda *a: None, lambda *a: None)
    v.rebuild(sc.preset)
    return v


def test_trail_pieces_are_sent_once_and_draw_the_record(server, paper):
    live = live_mod.LiveRun(paper)
    view = _view(server, paper)
    P = trails_mod.PIECE
    with sent() as count:
        for _ in range(4 * P + 7):
            live.step()
            view.trails.show(live.trail_window(), live)
    k = live.sim.k
    assert sorted(view.trails.pieces) == list(range(k // P))
    creations = {n: c for (t, n), c in count.items() if t == "LineSegmentsMessage"}
    assert creations == {f"/trails/piece{c}": 1 for c in range(k // P)}          # each piece sent once
    updates = [(t, n) for (t, n) in count if n and n.startswith("/trails/piece")
               and t not in ("LineSegmentsMessage", "SetSceneNodeVisibilityMessage")]
    assert not updates                                        # and never updated after
    # the pieces and the head together are the record's path of every robot, sample by sample
    xy = np.concatenate([live.sim.history("poses")[:, :, :2], live.sim.history("leader")[:, None, :2]], axis=1)
    R = xy.shape[1]
    for c, piece in view.trails.pieces.items():
        seg = np.asarray(piece.points).reshape(R, P, 2, 3)
        assert np.allclose(seg[:, :, 0, :2], np.swapaxes(xy[c * P:(c + 1) * P], 0, 1), atol=1e-6)
        assert np.allclose(seg[:, :, 1, :2], np.swapaxes(xy[c * P + 1:(c + 1) * P + 1], 0, 1), atol=1e-6)
    head = np.asarray(view.trails.head.points).reshape(R, P, 2, 3)
    n_head = k - (k // P) * P                                   # segments since the last whole piece
    assert np.allclose(head[:, :n_head, 1, :2], np.swapaxes(xy[(k // P) * P + 1:], 0, 1), atol=1e-6)
    assert np.allclose(head[:, n_head:, 1, :2], xy[-1][:, None, :], atol=1e-6)   # padded with the last point


def test_trail_pieces_leave_from_the_old_end_and_a_new_run_clears_them(server, paper, monkeypatch):
    monkeypatch.setattr(live_mod, "TRAIL_CAP", 60)
    live = live_mod.LiveRun(paper)
    view = _view(server, paper)
    P = trails_mod.PIECE
    for _ in range(6 * P):
        live.step()
        view.trails.show(live.trail_window(), live)
    k0 = live.sim.k - 59                                       # the window's first sample
    assert min(view.trails.pieces) == -(-k0 // P) and max(view.trails.pieces) == live.sim.k // P - 1
    fresh = live_mod.LiveRun(paper)
    view.trails.show(fresh.trail_window(), fresh)
    assert view.trails.pieces == {}


def test_a_formation_holding_its_shape_moves_with_about_two_messages(server, paper):
    live = live_mod.LiveRun(paper)
    view = _view(server, paper)
    steps: dict[str, list[int]] = {"start": [], "settled": [], "names": []}
    for k in range(260):
        before = live.sim.poses.copy()
        live.step()
        with sent() as count:
            view.show_state(live.sim.poses, live.sim.leader, move_slots=True)
            view.show_edges(paper.A, paper.B, live.sim.poses, live.sim.leader, True)
        # the names live in world coordinates under /labels (issue 23, item 9): counted apart
        names = sum(v for (_, name), v in count.items() if name and name.startswith("/labels/"))
        n = sum(count.values()) - names
        if k < 5:
            steps["start"].append(n)
        elif k >= 250:
            steps["settled"].append(n)
            steps["names"].append(names)
        # what is drawn is never further from the truth than the tolerance
        drawn = view.drawn_xy()
        truth = np.vstack([live.sim.poses[:, :2], live.sim.leader[None, :2]])
        assert np.abs(drawn - truth).max() <= scene_mod.MOVE_TOL * view.size + 1e-6, k
        labels = np.array([r.label.position[:2] for r in view.robots])         # in the world
        labels[:, 1] -= 0.55 * view.size                          # a label sits that far above its body
        assert np.abs(labels - truth[:-1]).max() <= scene_mod.LABEL_TOL * view.size + 1e-6, k
        assert np.abs(before).max() > 0
    # at the start the robots move relative to the leader: positions, labels and arrows are sent
    assert min(steps["start"]) >= 4
    # settled (shape error ~1e-3 m): /slots follows the leader and the headings turn; now and then the
    # slow drift of the shape passes the tolerance and the positions go once more
    assert np.median(steps["settled"]) == 2 and np.mean(steps["settled"]) < 2.5, steps["settled"]
    # the names travel with the formation: at most one position each (M + 1) and the scale bar's length
    assert max(steps["names"]) <= paper.M + 2, steps["names"]


def test_exact_frames_send_every_pose(server, paper):
    """The replay records with exact=True: every sample's poses, however little they moved."""
    live = live_mod.LiveRun(paper)
    view = _view(server, paper)
    for _ in range(250):
        live.step()
    with sent() as count:
        view.show_state(live.sim.poses, live.sim.leader, move_slots=True, exact=True)
    assert count[("SceneNodeUpdateMessage", "/slots/bodies")] == 2          # positions and headings
    assert np.allclose(view.drawn_xy()[:-1], live.sim.poses[:, :2], atol=1e-6)


def test_settling_time_kept_sample_by_sample_is_the_metric(paper):
    from core import metrics
    sc = paper.with_preset_changes(duration=40.0)
    live = live_mod.LiveRun(sc)
    seen = set()
    while not live.sim.done:
        live.step()
        t, e = live._cons_t.view(), live._cons.view()
        assert live.settling_time() == metrics.settling_time(t, e, metrics.CONVERGED_TOL)
        seen.add(live.settling_time() is None)
    assert seen == {True, False}                       # both before and after settling were compared
    res = core.simulate(sc)
    assert live.settling_time() == metrics.settling_time(res.t, metrics.consensus_error(res), metrics.CONVERGED_TOL)


def test_analysis_reuses_the_heading_loop_while_only_slots_move(paper, monkeypatch):
    from core import analysis
    calls = []
    real = analysis.heading_loop
    monkeypatch.setattr(analysis, "heading_loop", lambda sc: calls.append(1) or real(sc))
    analysis._LOOP_CACHE.clear()
    a0 = analysis.analyze(paper)
    p = paper.preset
    moved = p.model_copy(update={"followers": [f.model_copy(update={"offset": [f.offset[0] + 0.1, f.offset[1]]})
                                               for f in p.followers]})
    a1 = analysis.analyze(core.Scenario.from_preset(moved))
    assert len(calls) == 1 and a1.heading_loop_spectral_radius == a0.heading_loop_spectral_radius
    assert a1.transient_gain == a0.transient_gain
    heavier = p.model_copy(update={"mpc": p.mpc.model_copy(update={"R": 1000.0})})
    a2 = analysis.analyze(core.Scenario.from_preset(heavier))
    assert len(calls) == 2 and a2.heading_loop_spectral_radius != a0.heading_loop_spectral_radius
    analysis._LOOP_CACHE.clear()
    assert analysis.analyze(core.Scenario.from_preset(moved)) == a1           # the same figures computed anew


def test_prediction_pool_runs_only_the_newest_request(paper):
    from app.gui.predictor import PredictionPool, Predictor
    pool = PredictionPool(1)
    try:
        pool.warm(paper)
        got: list[tuple[int, core.Result]] = []
        fails: list = []
        pred = Predictor(lambda g, r, a, b, part: got.append((g, r)), lambda g, e: fails.append(e), pool=pool)
        runs_in_flight = []
        real_run = pool.run

        def counted(slot, gen, sc, *more):           # more: sweeps, present (issue 25)
            runs_in_flight.append(1)
            assert len(runs_in_flight) == 1            # never two of one session at once
            try:
                return real_run(slot, gen, sc, *more)
            finally:
                runs_in_flight.pop()
        pool.run = counted                             # type: ignore[method-assign]
        scs = [paper.with_preset_changes(duration=30.0 + i) for i in range(15)]
        for sc in scs:
            pred.request(sc)
            time.sleep(0.01)
        end = time.monotonic() + 60
        while (not got or got[-1][0] != 15) and time.monotonic() < end:
            time.sleep(0.02)
        assert not fails and got and got[-1][0] == 15
        assert len(got) < 5                            # the older requests were cancelled or replaced
        res = got[-1][1]
        ref = core.simulate(scs[-1])
        assert res.t[-1] == pytest.approx(44.0) and np.array_equal(res.poses, ref.poses)   # same bits as here
        pred.close()
    finally:
        pool.close()


def test_a_runs_memory_is_bounded_by_its_window(paper):
    sc = paper.with_preset_changes(duration=400.0)
    live = live_mod.LiveRun(sc)
    for _ in range(20):
        live.step()
    early = live.nbytes()
    for _ in range(live_mod.HISTORY_CAP + 30):
        live.step()
    assert len(live.sim.history("t")) == live_mod.HISTORY_CAP          # the window is full and has moved on
    assert live.nbytes() == early and early < 8e6                        # and the run holds no more than before


def test_a_new_heading_loop_is_analysed_in_the_pool_and_shown(paper, server):
    import threading
    import types

    from test_gui_session import FakeClient, _wait

    from app.gui import Session
    from app.gui import intents as it
    from app.gui.predictor import PredictionPool
    from core import analysis
    pool = PredictionPool(1)
    try:
        analysis._LOOP_CACHE.clear()
        got: list = []
        ev = threading.Event()
        pool.analyze(paper, lambda an, err: (got.append((an, err)), ev.set()))
        assert ev.wait(60)
        an, err = got[0]
        assert err is None and an == analysis.analyze(paper)               # the same analysis as here
        analysis._LOOP_CACHE.clear()
        assert not analysis.loop_known(paper)
        analysis.remember(paper, an)
        assert analysis.loop_known(paper)

        s = Session(types.SimpleNamespace(server=server, predictions=pool), FakeClient(server), paper.preset)
        try:
            s.post(it.TogglePin(0))                                          # R1 unpinned: a new loop
            assert s.wait_idle()
            text = lambda: s.views.panels.analysis.analysis.content         # noqa: E731
            _wait(lambda: "Spanning tree: NO" in text(), 60)
            assert analysis.loop_known(s.scenario)                           # remembered in this process
            s.post(it.EditSlot((0.1, 0.3)))                                  # same loop: analysed here, at once
            assert s.wait_idle() and "computing" not in text() and "Spanning tree: NO" in text()
        finally:
            s.close()
    finally:
        pool.close()


def test_prediction_workers_end_with_a_killed_server():
    """A server killed outright (no Ctrl-C) leaves no prediction worker or forkserver behind: a pool worker
    holds both ends of its task pipe and would wait forever, so it watches its owner."""
    import os
    import signal
    import subprocess
    import sys

    import psutil
    code = ("import time, core\n"
            "from app.gui.server import Designer\n"
            "from app.gui import design_edits as gd\n"
            "if __name__ == '__main__':\n"
            "    d = Designer(core.read_preset(gd.DEFAULT_PRESET), port=0)\n"
            "    d.predictions.warm(core.Scenario.from_preset(d.preset))\n"
            "    print('warm', flush=True)\n"
            "    time.sleep(300)\n")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=root, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True)
    try:
        assert proc.stdout is not None
        for line in proc.stdout:                              # viser's banner first
            if line.strip() == "warm":
                break
        helpers = psutil.Process(proc.pid).children(recursive=True)
        assert len(helpers) >= 2                             # the forkserver and at least one worker
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
        _, alive = psutil.wait_procs(helpers, timeout=30)
        assert not alive, [p.pid for p in alive]
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_long_run_is_previewed_first_then_predicted_whole(paper):
    """A run much longer than PREVIEW_S: its first PREVIEW_S s arrive first (the same bits as simulating them
    here), then the whole run with its stability curves."""
    from app.gui.predictor import PREVIEW_S, PredictionPool, Predictor
    pool = PredictionPool(1)
    try:
        got: list = []
        pred = Predictor(lambda g, r, a, b, part: got.append((g, r, a, part)), lambda g, e: got.append(e),
                         pool=pool)
        sc = paper.with_preset_changes(duration=120.0)
        pred.request(sc)
        end = time.monotonic() + 120
        while len(got) < 2 and time.monotonic() < end:
            time.sleep(0.02)
        assert [g[3] for g in got] == [True, False] and [g[0] for g in got] == [1, 1]
        first, whole = got[0][1], got[1][1]
        assert first.t[-1] == pytest.approx(PREVIEW_S) and got[0][2] is None
        assert np.array_equal(first.poses, core.simulate(sc.with_preset_changes(duration=PREVIEW_S)).poses)
        assert whole.t[-1] == pytest.approx(120.0) and got[1][2] is not None
        assert np.array_equal(whole.poses[:len(first.t)], first.poses)     # the preview is the run's beginning
        got.clear()
        pred.request(paper)                                                 # a short run: no preview
        while not got and time.monotonic() < end:
            time.sleep(0.02)
        time.sleep(0.3)
        assert [g[3] for g in got] == [False]
        pred.close()
    finally:
        pool.close()
