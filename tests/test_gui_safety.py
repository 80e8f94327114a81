"""Bodies and obstacles in the designer, through the session's public surface (no browser): the
Bodies switch, live radius and avoid, obstacles added, dragged, resized and removed (with undo), the
contact marks, status and the gaps plot, refusals that keep the design."""
from __future__ import annotations

import json
import types

import numpy as np
import pytest
from test_gui_session import FakeClient, _wait

import core
from app.gui import design_edits as gd
from app.gui import intents as it
from app.paths import presets_dir


def _session(preset):
    import viser

    from app.gui import Session
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    s = Session(types.SimpleNamespace(server=server), FakeClient(server), preset)
    return s, server


@pytest.fixture()
def bodies():
    s, server = _session(core.read_preset(presets_dir() / "paper-bodies-no-avoid.json"))
    yield s
    s.close()
    server.stop()


@pytest.fixture()
def paper():
    s, server = _session(core.read_preset(gd.DEFAULT_PRESET))
    yield s
    s.close()
    server.stop()


def test_bodies_switch_adds_and_removes_the_section_with_undo(paper):
    s = paper
    assert s.preset.safety is None and not s.views.scene.discs.visible
    s.post(it.SetBodies(True))
    assert s.wait_idle()
    assert s.preset.safety is not None and s.preset.safety.radius == gd.DEFAULT_BODY
    assert s.views.scene.discs.visible
    assert np.allclose(s.views.scene.discs.batched_scales, gd.DEFAULT_BODY)
    s.post(it.SetParam("safety.radius", "0.08", typed=True))
    _wait(lambda: s.preset.safety is not None and s.preset.safety.radius == 0.08)
    assert s.wait_idle() and np.allclose(s.views.scene.discs.batched_scales, 0.08)
    s.post(it.SetBodies(False))
    assert s.wait_idle()
    assert s.preset.safety is None and not s.views.scene.discs.visible
    s.post(it.Undo())
    assert s.wait_idle() and s.preset.safety is not None and s.preset.safety.radius == 0.08
    assert not s.errors, s.errors


def test_safety_fields_without_bodies_are_refused_with_the_field_named(paper):
    s = paper
    before = s.preset
    s.post(it.SetParam("safety.avoid", False))
    assert s.wait_idle()
    assert s.preset is before
    title, body = s.client.notes[-1]
    assert title.startswith("Refused") and "safety.avoid" in body and "body radius" in body
    s.post(it.SetBodies(True))
    s.post(it.SetParam("safety.radius", "-1", typed=True))
    _wait(lambda: any("safety.radius" in b for _, b in s.client.notes))
    assert s.wait_idle() and s.preset.safety.radius == gd.DEFAULT_BODY


def test_obstacles_added_dragged_resized_removed(paper):
    s = paper
    s.post(it.AddObstacle())
    assert s.wait_idle()
    assert gd.obstacle_count(s.preset) == 1 and s.preset.safety is not None     # bodies came on with it
    assert s.view.drag_mode == "Obstacles" and len(s.views.scene.obstacles) == 1
    assert s.views.scene.obstacles[0].gizmo.visible
    s.post(it.AddObstacle())
    assert s.wait_idle() and s.view.obstacle == 1 and len(s.views.scene.obstacles) == 2
    # a drag moves obstacle 1 (0-based) and is one undo step
    for phase, xy in (("start", (4.0, 3.0)), ("update", (4.2, 3.1)), ("end", (4.5, 3.3))):
        s.post(it.ObstacleDrag(1, phase, xy, 0.0))
    assert s.wait_idle()
    assert tuple(s.preset.safety.obstacles[1].center) == (4.5, 3.3)
    s.post(it.SelectObstacle(0))
    s.post(it.EditObstacle(radius=0.3))
    assert s.wait_idle()
    assert s.preset.safety.obstacles[0].radius == 0.3 and s.views.scene.obstacles[0].disc.scale == 0.3
    s.post(it.EditObstacle(radius=-0.3))
    assert s.wait_idle() and s.preset.safety.obstacles[0].radius == 0.3
    assert "safety.obstacles.0.radius" in s.client.notes[-1][1]
    s.post(it.RemoveObstacle())
    assert s.wait_idle() and gd.obstacle_count(s.preset) == 1 and len(s.views.scene.obstacles) == 1
    assert tuple(s.preset.safety.obstacles[0].center) == (4.5, 3.3)      # the dragged one is left
    s.post(it.Undo())
    assert s.wait_idle() and gd.obstacle_count(s.preset) == 2
    s.post(it.Undo())                                                   # the resize
    assert s.wait_idle() and s.preset.safety.obstacles[0].radius == gd.DEFAULT_OBSTACLE
    s.post(it.Undo())                                                   # the drag, in one step
    assert s.wait_idle() and tuple(s.preset.safety.obstacles[1].center) != (4.5, 3.3)
    assert gd.obstacle_count(s.preset) == 2
    assert not s.errors, s.errors


def test_contacts_marked_in_the_scene_status_and_plot(bodies):
    s = bodies
    s.post(it.SetSpeed("max"))
    s.post(it.Play())
    _wait(lambda: s.sim_k >= 170, 120)          # R1 meets the obstacle at about 15.6 s
    s.post(it.Pause())
    assert s.wait_idle()
    contacts = s.live.contacts
    assert contacts[0].words == "R2 and the leader touch" and abs(contacts[0].t - 0.1) < 1e-9
    assert any(c.obstacle == 0 and c.i == 0 for c in contacts)            # R1 touches obstacle 1
    _wait(lambda: s.views.scene.contacts.visible and len(s.views.scene.contacts.points) == len(contacts), 20)
    _wait(lambda: "CONTACT: R2 and the leader touch at 0.1 s (1 more since)" in
          s.views.panels.run.status.content.replace("\\", ""), 10)          # markdown-escaped
    _wait(lambda: f"contacts ({len(contacts)})" in s.views.panels.analysis.run_so_far.content and
          "0.1 s: R2 and the leader touch" in s.views.panels.analysis.run_so_far.content.replace("\\", ""), 10)
    # the gaps plot: the run's smallest distances with the 2r line, against an independent computation
    hit = next(c.t for c in contacts if c.obstacle == 0)
    _wait(lambda: s.views.panels.plots.plots["gaps"].data[0][-1] >= hit, 20)      # drawn past R1's hit
    t, pair, two_r, clear, zero, _shown = s.views.panels.plots.plots["gaps"].data    # last: the shown-time line
    P = np.concatenate([s.sim.history("poses")[:, :, :2], s.sim.history("leader")[:, None, :2]], axis=1)
    D = np.linalg.norm(P[:, :, None] - P[:, None], axis=-1) + np.where(np.eye(6, dtype=bool), np.inf, 0)
    ts = s.sim.history("t")                     # the plot's data are float32 on the wire: nearest sample
    k = np.clip(np.searchsorted(ts, np.asarray(t, float) - 1e-4), 0, len(ts) - 1)
    scale = 1.0 if np.nanmax(pair) >= 0.05 else 1e3
    assert np.allclose(pair / scale, D.min(axis=(1, 2))[k], rtol=1e-6, atol=1e-7)
    assert np.allclose(two_r / scale, 0.1) and np.nanmin(clear) < 0 and np.allclose(zero, 0)


def test_avoid_is_live_and_keeps_the_run(bodies):
    s = bodies
    s.post(it.SetParam("safety.avoid", True))
    assert s.wait_idle() and s.preset.safety.avoid and s.sim.safety is not None
    s.post(it.SetSpeed("max"))
    s.post(it.Play())
    _wait(lambda: s.sim_k >= 20, 60)
    s.post(it.Pause())
    assert s.wait_idle()
    assert not s.live.contacts and s.sim.history("avoided").any()
    k = s.sim_k
    s.post(it.SetParam("safety.avoid", False))        # live: the run goes on from where it is
    assert s.wait_idle() and s.sim_k == k and s.sim.safety is None
    assert not s.errors, s.errors


def test_saved_preset_keeps_bodies_and_obstacles(bodies):
    s = bodies
    s.post(it.SavePreset())
    assert s.wait_idle()
    name, content = s.client.downloads[-1]
    saved = core.parse_preset(content)
    assert saved.safety == s.preset.safety and json.loads(content)["safety"]["obstacles"]
