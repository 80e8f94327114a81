"""Browser test of "drag slots live while running": R1's slot is dragged with the real mouse while the
simulation plays, in real headless Chromium (Playwright, Debian chromium).

One designer (port=0) and one browser per module; the server-side session state is the oracle.
"""
from __future__ import annotations

import json
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from browser_util import VIEWPORT, click_run, project, reset, row, unproject, wait_for

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


def _view(page, name):
    row(page, "View").get_by_role("button", name=name, exact=True).click()


def _leader_relative_camera(s):
    """The camera of the 'Follow leader' view in coordinates relative to the leader.

    In that view the worker puts the camera at leader + look_off + cam_off in the same atomic update that
    moves /slots (the frame the slot gizmos hang under) to the leader, so a slot gizmo keeps a fixed place on
    the screen while the leader drives on. Projecting leader-relative points with this camera gives that
    place without racing the leader's motion or the client's camera echoes."""
    look_off, cam_off = s.view.follow_offsets
    cam = s.client.camera
    return SimpleNamespace(camera=SimpleNamespace(position=np.asarray(look_off, float) + np.asarray(cam_off, float),
                                                  wxyz=np.asarray(cam.wxyz, float), fov=float(cam.fov)))


class _Monitor:
    """Samples (sim_k, playing, simulation object) from a side thread while the mouse drags."""

    def __init__(self, s, interval=0.05):
        self.s, self.interval, self.samples = s, interval, []
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            s = self.s
            self.samples.append((s.sim_k, s.playing, id(s.sim)))
            self._stop.wait(self.interval)

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join(5)


@pytest.mark.parametrize("view", ["Follow leader", "Whole run"])
def test_drag_slot_while_playing_retargets_the_running_simulation(tab, view):
    """Drag R1's slot with the mouse while the run plays; the run keeps going and R1 moves to the new slot.

    The slot gizmos hang under /slots, which the worker moves to the leader 25 times a second. In the
    'Follow leader' view the camera moves with it, so the gizmo keeps its place on the screen. In the fixed
    'Whole run' view the gizmo drifts with the leader (about 57 px/s at 1x), so the run plays at 0.25x there
    to let the mouse grab it; the client's drag keeps the grabbed point fixed in the world and reports it
    relative to /slots, so /slots must hold still during the drag or the leader's travel is taken off the
    new offset (guards Session.slots_held: without it a 0.36 m drag landed 1.1 m away).
    The simulation is never paused during the drag.

    Asserted:
    * the run is not reset or stopped by the drag: the same Simulation object, playing at every sample taken
      during the drag, sim_k never decreasing and larger after the drag; no "Run reset" notification;
    * the design's R1 offset moved by the mouse's displacement (left and up on the screen = -x, +y),
      within 15 %: the offset is relative to the leader, so the leader's motion must not leak into it;
      the other followers' offsets and every start pose are unchanged;
    * the running simulation took the new pattern: s.sim.scenario holds R1's new offset and the running controller measures with it
      (within 1e-9) and the others' old ones;
    * consensus behaviour follows the new slot, 10 simulated seconds after the drag: consensus drives
      p_i - d_i to the leader's position (the transform (7) of core/model.py is taken of the pose shifted by
      the offset), so R1's position relative to the leader, p_1 - p_L, must end nearer the NEW offset than
      when the drag ended, within 30 % of the drag distance of it, and away from the old one; and R1's
      consensus errors e1, e2 measured with the new offsets (Simulation.errors, as recorded in the
      run's history) must have at least halved since the drag ended (they decay with a time constant of
      about 5 s in this preset). These are read from the history after Pause, so poses and leader match.
    """
    from app.gui import intents as it
    from app.gui.look import GIZMO_PX, Z_SLOT_GIZMO
    from core.controller import Controller
    page, s = tab
    follow = view == "Follow leader"
    reset(page, s)
    # a longer run (setup, not under test): the 30 s of the paper's preset would leave a slow machine little
    # time after the drag; a duration edit at t = 0 only rebuilds the (unstarted) run
    duration0 = s.preset.duration
    s.post(it.SetParam("duration", 120.0))
    wait_for(lambda: s.wait_idle() and s.preset.duration == 120.0 and s.sim.scenario.duration == 120.0, 30,
             what="the longer run")
    before = json.loads(s.preset_json())
    off0 = np.array(s.preset.followers[0].offset, float)
    others0 = np.array([f.offset for f in s.preset.followers[1:]], float)

    if follow:   # wait until the browser really draws with the follow camera (it echoes the camera back)
        _view(page, "Follow leader")
        wait_for(lambda: s.wait_idle() and s.view.follow and s.view.follow_offsets is not None, 30,
                 what="follow view")
        height = float(s.view.follow_offsets[1][2])
        wait_for(lambda: abs(float(s.client.camera.position[2]) - height) < 1e-3, 30,
                 what="the browser camera in the follow view")
    else:
        s.post(it.SetSpeed("0.25x"))
        wait_for(lambda: s.wait_idle() and s.speed == "0.25x" and not s.view.follow, 30, what="0.25x")

    # 1. play until the run has advanced
    click_run(page, "Play")
    wait_for(lambda: s.playing and s.sim_t > 1.0, 90, what="the simulation to advance past 1 s")
    sim = s.sim
    n_notes = len(s.notifications)

    # 2. grab R1's slot gizmo (its XY-plane square) and drag it left and up, with the real mouse
    h = GIZMO_PX / 7 * 1.7                            # centre of the plane square, screen pixels

    def gizmo():
        if follow:   # leader-relative: the gizmo sits at leader + offset, the camera keeps its place to it
            cam, slot = _leader_relative_camera(s), (off0[0], off0[1], Z_SLOT_GIZMO)
        else:
            cam, L = s.client, s.sim.leader
            slot = (L[0] + off0[0], L[1] + off0[1], Z_SLOT_GIZMO)
        u, v = project(cam, slot)
        return cam, u + h, v - h

    du, dv = (-120.0, -90.0) if follow else (-60.0, -45.0)
    cam, u, v = gizmo()
    page.mouse.move(u, v)
    page.wait_for_timeout(300)                        # hover first
    cam, u, v = gizmo()                               # where it is now (it drifts in the fixed view)
    assert 0 < u + du and u < VIEWPORT["width"] - 420 and 0 < v + dv and v < VIEWPORT["height"], (u, v)
    expect = unproject(cam, u + du, v + dv, Z_SLOT_GIZMO)[:2] - unproject(cam, u, v, Z_SLOT_GIZMO)[:2]
    assert expect[0] < -0.05 and expect[1] > 0.05, expect    # -x, +y in the world
    page.mouse.move(u, v)
    n_ev = len(s.drag_events)
    k0, t0 = s.sim_k, s.sim_t
    with _Monitor(s) as mon:
        page.mouse.down()
        page.mouse.move(u + du, v + dv, steps=8)
        page.mouse.up()
        wait_for(lambda: ("end", 0) in s.drag_events[n_ev:], 60, what="the drag end event")
        s.wait_idle()
    t_drag = time.perf_counter()
    ev = s.drag_events[n_ev:]
    assert ev[0] == ("start", 0) and ev[-1] == ("end", 0) and ("update", 0) in ev, ev
    assert all(i == 0 for _, i in ev), ev

    # 3a. the run went on through the drag
    ks = [k for k, _, _ in mon.samples]
    assert len(mon.samples) >= 5, mon.samples
    assert all(p for _, p, _ in mon.samples), "the run stopped playing during the drag"
    assert all(i == id(sim) for _, _, i in mon.samples) and s.sim is sim, "the run was rebuilt (reset)"
    assert all(b >= a for a, b in zip(ks, ks[1:])) and ks[0] >= k0, ks
    assert s.playing and s.sim_k > k0 and s.sim_t > t0, (k0, s.sim_k)
    assert not any("reset" in title.lower() for title, _ in s.notifications[n_notes:]), s.notifications[n_notes:]

    # 3b. the design: R1's offset moved with the mouse, nothing else changed
    off1 = np.array(s.preset.followers[0].offset, float)
    moved = off1 - off0
    print(f"\n[live drag] t {t0:.1f} -> {s.sim_t:.1f} s, k {k0} -> {s.sim_k}; R1 offset {off0} -> {off1} "
          f"(mouse: {expect}), {len(ev)} drag events")
    assert moved[0] < -0.05 and moved[1] > 0.05, (off0, off1)
    assert np.linalg.norm(moved - expect) < 0.15 * np.linalg.norm(expect), (moved, expect)
    after = json.loads(s.preset_json())
    assert after["followers"][1:] == before["followers"][1:]
    assert after["followers"][0]["pose"] == before["followers"][0]["pose"]
    assert after["leader"] == before["leader"]

    # 3c. the running simulation took the new pattern
    assert s.sim is sim
    np.testing.assert_allclose(sim.scenario.offsets[0], off1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sim.scenario.offsets[1:], others0, rtol=0, atol=1e-9)
    # the running controller measures with them: its errors are a fresh controller's for that scenario
    _, _, e1_new, e2_new = Controller(sim.scenario).measure(sim.poses, sim.leader)
    np.testing.assert_allclose(sim.errors[0], e1_new, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.errors[1], e2_new, rtol=0, atol=1e-12)

    # 3d. ten simulated seconds later R1 sits at the new slot
    if not follow:
        s.post(it.SetSpeed("1x"))             # not a reset: the same run goes on
    t_end = s.sim_t
    wait_for(lambda: s.sim_t >= t_end + 10.0 or not s.playing, 240, what="10 more simulated seconds")
    assert s.playing and s.sim is sim, (s.message, s.sim_t)
    click_run(page, "Pause")
    wait_for(lambda: s.wait_idle() and not s.playing, 30, what="pause")
    assert s.sim is sim and s.sim_k > k0
    res = sim.result()                       # the run's history, consistent now that it is paused
    i_end = int(np.searchsorted(res.t, t_end + 1e-9))      # the first period after the drag ended
    assert i_end < len(res.t) - 50, (t_end, res.t[-1])
    rel = res.poses[:, 0, :2] - res.leader[:, :2]          # p_1 - p_L
    d_new = np.linalg.norm(rel - off1, axis=1)
    d_old = np.linalg.norm(rel - off0, axis=1)
    err = np.maximum(np.abs(res.e1[:, 0]), np.abs(res.e2[:, 0]).max(axis=1))   # R1's consensus errors
    e1, e2 = sim.errors                                                        # with the new offsets
    np.testing.assert_allclose([e1[0], *e2[0]], [res.e1[-1, 0], *res.e2[-1, 0]], rtol=0, atol=1e-12)
    jump = float(np.linalg.norm(moved))
    print(f"[live drag] t = {res.t[i_end]:.1f} -> {res.t[-1]:.1f} s: |p1 - pL - d_new| {d_new[i_end]:.4f} -> "
          f"{d_new[-1]:.4f} m, |p1 - pL - d_old| -> {d_old[-1]:.4f} m (slot moved {jump:.3f} m); R1 consensus "
          f"error {err[i_end]:.4f} -> {err[-1]:.4f}; {time.perf_counter() - t_drag:.1f} s after the drag end")
    assert d_new[-1] < 0.3 * jump and d_new[-1] < d_new[i_end], (d_new[i_end], d_new[-1], jump)
    assert d_old[-1] > 0.7 * jump, (d_old[-1], jump)
    assert err[-1] < 0.5 * err[i_end], (err[i_end], err[-1])

    # 4. clean state
    reset(page, s)
    s.post(it.SetParam("duration", float(duration0)))
    wait_for(lambda: s.wait_idle() and s.preset.duration == duration0, 30, what="the duration restored")
    _view(page, "Whole run")
    wait_for(lambda: s.wait_idle() and not s.view.follow, 30, what="the whole-run view")
    s.post(it.SetSpeed("1x"))
    assert not s.errors, s.errors
