"""The imperfect network in the browser designer's session (no browser): live parameters, links down
faded, the range circle around the selected robot, the live spanning-tree status."""
from __future__ import annotations

import types
from pathlib import Path

import numpy as np
import pytest
from test_gui_session import FakeClient, _wait

import core
from app.gui import intents as it
from app.gui import look
from app.gui import network_look as nl

PRESETS = Path(__file__).resolve().parents[1] / "presets"


@pytest.fixture()
def lossy_session():
    import viser

    from app.gui import Session
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    p = core.read_preset(PRESETS / "paper-lossy.json")
    s = Session(types.SimpleNamespace(server=server), FakeClient(server), p)
    yield s
    s.close()
    server.stop()


def test_links_down_are_faded_and_the_range_circle_follows_the_selection(lossy_session):
    s = lossy_session
    s.post(it.Step())
    assert s.wait_idle()
    net = s.sim.network
    up = net.last_delivered
    assert not up.all()                                   # R1->R4, R2->R5 start out of range (1.4 m > 1.2 m)
    sc = s.sim.scenario
    _, cols = look.edge_arrows(sc.A, sc.B, s.sim.poses[:, :2], s.sim.leader[:2], s.views.scene.size)
    faded = nl.faded_colours(cols, up)

    def drawn():       # the worker draws the step's frame a moment after the step (its drawing rate)
        e = s.views.scene.edges
        return e is not None and np.array_equal(np.asarray(e.colors), np.where(up[:, None], cols, faded))
    _wait(drawn, 10)
    shown = np.asarray(s.views.scene.edges.colors)
    assert np.array_equal(shown[up], cols[up])
    assert np.array_equal(shown[~up], faded[~up]) and not np.array_equal(shown[~up], cols[~up])
    ring = s.views.network.range_circle
    _wait(lambda: ring.visible, 10)
    pts = np.asarray(ring.points)[:, 0, :2]
    sel = s.view.selected
    centre = s.sim.leader[:2] if sel < 0 else s.sim.poses[sel, :2]
    assert np.allclose(np.hypot(*(pts - centre).T), 1.2, atol=1e-5)
    _wait(lambda: "Network now:" in s.views.panels.run.status.content, 10)
    status = s.views.panels.run.status.content
    assert "Network now:" in status and f"{int(up.sum())} of {len(up)} links" in status
    assert ("spanning tree of those links: yes" in status) == net.spanning_tree


def test_network_parameters_apply_live(lossy_session):
    s = lossy_session
    for _ in range(3):
        s.post(it.Step())
    assert s.wait_idle()
    k = s.sim_k
    s.post(it.SetParam("network.loss", "0.5", typed=False))
    s.post(it.SetParam("network.delay", "2", typed=False))
    s.post(it.SetParam("network.range", "", typed=False))          # empty: unlimited
    assert s.wait_idle()
    assert s.sim_k == k and not s.errors, s.errors
    net = s.sim.scenario.network
    assert (net.loss, net.delay, net.range) == (0.5, 2, None)
    s.post(it.Step())
    assert s.wait_idle()
    assert s.sim.network.stats()["max_age"] >= 2
    _wait(lambda: not s.views.network.range_circle.visible, 10)         # hidden at the next frame
    s.post(it.SetParam("network.loss", "1.5", typed=False))       # refused, state unchanged
    assert s.wait_idle()
    assert s.sim.scenario.network.loss == 0.5 and any("network.loss" in b for _, b in s.notifications)
