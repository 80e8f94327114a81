"""A scenario that changes over time, played in the designer (no browser): the browser runs the preset's
timeline with the engine's Simulation, and a change that moves the goal is not called a divergence."""
from __future__ import annotations

import time

import numpy as np
from test_gui_safety import _session
from test_gui_session import _wait

import core
from app.gui import camera
from app.gui import intents as it
from app.paths import presets_dir


def test_lost_pin_plays_to_the_end_without_a_divergence_stop():
    p = core.read_preset(presets_dir() / "lost-pin.json")
    s, server = _session(p)
    try:
        s.post(it.SetSpeed("max"))
        s.post(it.Play())
        time.sleep(0.5)
        _wait(lambda: not s.playing and s.sim_k > 0, 300)
        assert s.wait_idle()
        assert s.status == "finished" and not s.diverging, s.status
        # the designer's run is the engine's run of the same preset
        ref = core.simulate(core.Scenario.from_preset(p))
        assert np.array_equal(s.sim.history("poses")[-1], ref.poses[-1])
        assert not s.errors, s.errors
    finally:
        s.close()
        server.stop()


def test_camera_fits_the_scheduled_leader_path():
    sc = core.load_preset(presets_dir() / "figure8-paper.json")
    path = camera.leader_path(sc.preset)
    ref = sc.leader_path()[:, :2]
    assert np.allclose(path[0], ref[0]) and np.allclose(path[-1], ref[-1])
    # every point drawn lies on the engine's path (a constant-twist circle would leave it after the flip)
    d = np.min(np.linalg.norm(path[:, None] - ref[None], axis=-1), axis=1)
    assert d.max() < 1e-9


def test_a_saved_plot_draws_the_changes_up_to_now():
    """Save plot (SVG) of a design with a change at 0.5 s: the change line is in the file once the run has
    passed it, and not before."""
    p = core.read_preset(presets_dir() / "paper-section-vi.json")
    raw = p.model_dump(mode="json")
    raw["events"] = [{"t": 0.5, "pin": 1, "weight": 0.5}]
    s, server = _session(core.parse_preset(raw))
    try:
        for _ in range(3):
            s.post(it.Step())
        s.post(it.SavePlot("e1", "svg"))
        assert s.wait_idle()
        _wait(lambda: len(s.client.downloads) == 1, 30)
        assert b"scenario change" not in s.client.downloads[0][1]
        for _ in range(5):
            s.post(it.Step())
        s.post(it.SavePlot("e1", "svg"))
        assert s.wait_idle()
        _wait(lambda: len(s.client.downloads) == 2, 30)
        assert b"scenario change" in s.client.downloads[1][1]
    finally:
        s.close()
        server.stop()
