"""Issue 23, item 11: in the Whole-run view (a camera that stays put) the scale bar stays where the view found
room for it, on the screen, while the formation moves on; in the Follow view it travels with the formation.
Checked on the scene's own state (the bar's points under /slots plus where /slots is, the label's place)."""
from __future__ import annotations

import math
import types

import numpy as np
import pytest
from test_gui_session import FakeClient, _wait

import core
from app.gui import design_edits as gd
from app.gui import intents as it


@pytest.fixture()
def session():
    import viser

    from app.gui import Session
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    s = Session(types.SimpleNamespace(server=server), FakeClient(server), core.read_preset(gd.DEFAULT_PRESET))
    yield s
    s.close()
    server.stop()


def _bar(s):
    """The bar's centre in the world (m) and its label's place (m)."""
    sc = s.views.scene
    pts = np.asarray(sc.scale_bar.points, float)[0]
    centre = pts.mean(axis=0)[:2] + np.asarray(sc.slot_root.position, float)[:2]
    return centre, np.asarray(sc.names.scale.position, float)[:2]


def _on_screen(s, xy, W=1280, H=800):
    fit = s.views.fit
    m_px = 2.0 * fit.height * math.tan(fit.fov / 2) / H
    u = (xy[0] - fit.look_at[0]) / m_px + W / 2
    v = H / 2 - (xy[1] - fit.look_at[1]) / m_px
    return 0 <= u <= W and 0 <= v <= H


def test_whole_run_bar_stays_put_on_screen_and_follow_bar_travels(session):
    s = session
    s.post(it.SetView("run"))
    s.wait_idle()
    c0, lab0 = _bar(s)
    assert _on_screen(s, c0) and _on_screen(s, lab0)
    leader0 = np.asarray(s.sim.leader[:2], float).copy()
    s.post(it.SetSpeed("max"))
    s.post(it.Play())
    _wait(lambda: s.sim_k >= 150)
    s.post(it.Pause())
    s.wait_idle()
    s.wait_idle()
    moved = np.linalg.norm(np.asarray(s.sim.leader[:2], float) - leader0)
    assert moved > 1.0                                    # the formation went on: the leader is > 1 m further
    c1, lab1 = _bar(s)
    assert np.allclose(c1, c0, atol=1e-5) and np.allclose(lab1, lab0, atol=1e-5)
    assert _on_screen(s, c1) and _on_screen(s, lab1)
    # the Follow view: the bar is placed by the leader, and travels with it
    s.post(it.SetView("follow"))
    s.wait_idle()
    f0, _ = _bar(s)
    rel0 = f0 - np.asarray(s.sim.leader[:2], float)
    s.post(it.Play())
    _wait(lambda: s.sim_k >= 200)
    s.post(it.Pause())
    s.wait_idle()
    f1, _ = _bar(s)
    rel1 = f1 - np.asarray(s.sim.leader[:2], float)
    assert np.allclose(rel1, rel0, atol=1e-5) and np.linalg.norm(f1 - f0) > 0.1
