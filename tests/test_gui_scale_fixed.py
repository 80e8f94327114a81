"""Issue 23, item 11: in the Whole-run view (a camera that stays put) the scale bar stays where the view found
room for it, on the screen and clear of every robot's path, while the formation moves on; in the Follow view
it travels with the formation. Checked on the scene's own state (the bar's ends, the label's place and box)
projected with the view's camera fit."""
from __future__ import annotations

import math
import types

import numpy as np
import pytest
from test_gui_session import FakeClient, _wait

import core
from app.gui import design_edits as gd
from app.gui import intents as it

W, H = 1600, 900          # a projector's page


def _open(preset_path):
    import viser

    from app.gui import Session
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    client = FakeClient(server)
    client.camera.image_width, client.camera.image_height = W, H
    return server, Session(types.SimpleNamespace(server=server), client, core.read_preset(preset_path))


@pytest.fixture()
def session():
    server, s = _open(gd.DEFAULT_PRESET)
    yield s
    s.close()
    server.stop()


@pytest.fixture()
def wedge():
    server, s = _open(next(path for _, path in gd.bundled_presets() if path.name == "wedge-to-line.json"))
    yield s
    s.close()
    server.stop()


def _bar(s):
    """The bar's two ends (2, 2) m in the world and its label's place (2,) m."""
    sc = s.views.scene
    ends = sc.scale.ends(np.asarray(sc.slot_root.position, float))[:, :2]
    return ends, np.asarray(sc.names.scale.position, float)[:2]


def _px(s, xy):
    """World (x, y) m -> page pixels (u, v) for the view's fitted camera (straight down), and m per px."""
    fit = s.views.fit
    m_px = 2.0 * fit.height * math.tan(fit.fov / 2) / H
    return np.array([(xy[0] - fit.look_at[0]) / m_px + W / 2, H / 2 - (xy[1] - fit.look_at[1]) / m_px]), m_px


def _on_screen(s, xy):
    from app.gui.camera import visible_width
    (u, v), _ = _px(s, xy)
    return 0 <= u <= visible_width(W) and 0 <= v <= H


def _seg_dist(P, a, b):
    """The distances (n,) m of points P (n, 2) m from the segment a-b."""
    d = b - a
    t = np.clip((P - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
    return np.hypot(*(P - a - t[:, None] * d).T)


def test_whole_run_bar_stays_put_on_screen_and_follow_bar_travels(session):
    s = session
    s.post(it.SetView("run"))
    s.wait_idle()
    (a0, b0), lab0 = _bar(s)
    assert _on_screen(s, a0) and _on_screen(s, b0) and _on_screen(s, lab0)
    leader0 = np.asarray(s.sim.leader[:2], float).copy()
    s.post(it.SetSpeed("max"))
    s.post(it.Play())
    _wait(lambda: s.sim_k >= 150)
    s.post(it.Pause())
    s.wait_idle()
    s.wait_idle()
    moved = np.linalg.norm(np.asarray(s.sim.leader[:2], float) - leader0)
    assert moved > 1.0                                    # the formation went on: the leader is > 1 m further
    (a1, b1), lab1 = _bar(s)
    assert np.allclose([a1, b1], [a0, b0], atol=1e-5) and np.allclose(lab1, lab0, atol=1e-5)
    # the Follow view: the bar is placed by the leader, and travels with it
    s.post(it.SetView("follow"))
    s.wait_idle()
    f0 = _bar(s)[0].mean(axis=0)
    rel0 = f0 - np.asarray(s.sim.leader[:2], float)
    s.post(it.Play())
    _wait(lambda: s.sim_k >= 200)
    s.post(it.Pause())
    s.wait_idle()
    f1 = _bar(s)[0].mean(axis=0)
    rel1 = f1 - np.asarray(s.sim.leader[:2], float)
    assert np.allclose(rel1, rel0, atol=1e-5) and np.linalg.norm(f1 - f0) > 0.1


def test_wedge_to_line_whole_run_bar_on_the_page_and_off_every_path(wedge):
    """wedge-to-line at 1600 x 900 in the Whole-run view, played to its end: at every look the bar's ends and
    its label's whole box are on the visible part of the page (left of the panel, above the bottom edge), and
    no robot's path over the whole run (the recorded poses, the leader's) comes within a body's reach of the
    bar or into the label's box. Before: the bar travelled 3 body sizes under the slots, "1 m" fell below the
    page (914-934 px of 900) and the bar lay on the paths the formation had driven."""
    from app.gui.camera import visible_width
    from app.gui.labels import label_box
    s = wedge
    _wait(lambda: s.pred_result is not None, 60)        # the whole run's prediction, which the view frames
    s.post(it.SetView("run"))
    s.wait_idle()
    s.post(it.SetSpeed("max"))
    seen = []
    for k in (0, 150, 300, 450, 599):
        s.post(it.Play())
        s.wait_idle()
        _wait(lambda k=k: s.sim_k >= k or not s.playing, 120)
        s.post(it.Pause())
        s.wait_idle()
        seen.append(_bar(s))
    s.post(it.Pause())
    s.wait_idle()
    res = s.sim.result()
    assert res.t[-1] > 55.0                               # the run was played (nearly) to its end
    paths = np.vstack([res.poses[:, :, :2].reshape(-1, 2), res.leader[:, :2]])
    reach = 0.65 * 1.15 * s.views.scene.size            # an arrowhead's farthest point from its centre, m
    lab = s.views.scene.names.scale
    for (a, b), at in seen:
        (ua, va), m_px = _px(s, a)
        (ub, vb), _ = _px(s, b)
        x0, y0, x1, y1 = label_box(at, lab.text, lab.anchor, lab.font_screen_scale, m_px)
        (lu0, lv1), _ = _px(s, (x0, y0))
        (lu1, lv0), _ = _px(s, (x1, y1))
        print(f"\n[scale] bar ({ua:.0f}, {va:.0f})-({ub:.0f}, {vb:.0f}) px, '{lab.text}' in "
              f"({lu0:.0f}, {lv0:.0f})-({lu1:.0f}, {lv1:.0f}) px; nearest path point "
              f"{_seg_dist(paths, a, b).min():.3f} m (reach {reach:.3f} m)")
        for u, v in ((ua, va), (ub, vb), (lu0, lv0), (lu1, lv1)):
            assert 0 <= u <= visible_width(W) and 0 <= v <= H, f"the scale bar or its label off the page at ({u}, {v})"
        assert _seg_dist(paths, a, b).min() > reach, "the scale bar lies on a robot's path"
        inside = (paths[:, 0] > x0 - reach) & (paths[:, 0] < x1 + reach) & (paths[:, 1] > y0 - reach) \
            & (paths[:, 1] < y1 + reach)
        assert not inside.any(), f"'{lab.text}' lies on a robot's path"
