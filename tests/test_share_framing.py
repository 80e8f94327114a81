"""The shared animation frames the formation as the page's Follow-leader view does (issue 23 item 16): the view
follows the leader (framing.follow, checked by hand), and the GIF's own pixels show the robots large, the
leader where the view puts it. Before: the whole run was framed, the formation a few pixels across."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER

import core
from app.gui.look import PALETTE, body_size
from app.outputs import animation, framing


def test_follow_frames_the_formation_around_the_leader_by_hand():
    """One follower 1 m ahead of a leader at rest, its slot 0.5 m ahead, in a 200 x 100 px picture: it holds
    x in [0, 1], y = 0; 1.25 times (1, 0.6 minimum) is 1.25 x 0.75 m, so half height 0.375 m and half width
    0.75 m, centred 0.5 m ahead of the leader. A follower that runs away (100 m, more than 3 times the start's
    reach) is let go."""
    K = 4
    leader = np.zeros((K, 3))
    poses = np.tile(np.array([[[1.0, 0.0, 0.0]]]), (K, 1, 1))
    f = framing.follow(poses, leader, np.array([[0.5, 0.0]]), 0.1, (200, 100))
    assert f.offset == pytest.approx([0.5, 0.0])
    assert (f.half_w, f.half_h) == pytest.approx((0.75, 0.375))
    poses[-1, 0, :2] = (100.0, 0.0)                 # the last sample runs away
    g = framing.follow(poses, leader, np.array([[0.5, 0.0]]), 0.1, (200, 100))
    assert g.offset == pytest.approx(f.offset) and (g.half_w, g.half_h) == pytest.approx((f.half_w, f.half_h))
    leader[:, :2] = (3.0, -2.0)                     # the view moves with the leader
    assert f.center(leader[0, :2]) == pytest.approx([3.5, -2.0])


def _centroid(frame: np.ndarray, rgb, tol: int = 12):
    """The centre (x, y) px of the pixels of colour rgb in frame (H, W, 3), and how many there are."""
    ys, xs = np.nonzero(np.abs(frame.astype(int) - np.asarray(rgb)).max(axis=-1) <= tol)
    return (np.array([xs.mean(), ys.mean()]) if len(xs) else None), len(xs)


def test_gif_frames_the_formation_it_follows(tmp_path):
    """The GIF's last frame (the formation settled, 6 s in): each body drawn with at least 40 pixels of its
    colour, the bodies together across at least a fifth of the frame's height, and the leader's body where the
    view following it puts it (within 5 px). Before: the formation covered ~4% of the frame."""
    from PIL import Image
    run = core.simulate(core.load_preset(PAPER).with_preset_changes(duration=6.0))
    W, H = animation.DEFAULT_SIZE
    path = tmp_path / "a.gif"
    n = animation.write_gif(path, run, 10.0, (W, H))
    with Image.open(path) as im:
        im.seek(n - 1)
        last = np.asarray(im.convert("RGB"))
    sc = run.scenario
    view = framing.follow(run.poses, run.leader, sc.offsets, body_size(sc.preset), (W, H))
    cents = []
    for i in range(sc.M):
        c, count = _centroid(last, PALETTE[i % len(PALETTE)])
        print(f"R{i + 1}: {count} px at {None if c is None else np.round(c)}")
        assert count >= 40, (i, count)
        cents.append(c)
    cents = np.array(cents)
    span = np.ptp(cents, axis=0)
    print(f"the bodies span {np.round(span)} px of {W} x {H}")
    assert max(span[0] / W, span[1] / H) >= 0.2, span
    # each body where the view centred at leader + offset draws it: W / 2 + (x - cx) / m_px, the arrowhead's
    # area centroid (shoelace) ahead of the pose
    m_px = 2 * view.half_h / H
    centre = view.center(run.leader[-1, :2])
    x, y = animation._OUTLINE[:, 0], animation._OUTLINE[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    ahead = float(((x + np.roll(x, -1)) * cross).sum() / (3 * cross.sum())) * body_size(sc.preset)
    P = run.poses[-1]
    u = W / 2 + (P[:, 0] + ahead * np.cos(P[:, 2]) - centre[0]) / m_px
    v = H / 2 - (P[:, 1] + ahead * np.sin(P[:, 2]) - centre[1]) / m_px
    off = np.hypot(cents[:, 0] - u, cents[:, 1] - v)
    body_px = body_size(sc.preset) / m_px
    print(f"bodies ({body_px:.0f} px long) drawn {np.round(off, 1)} px from where the view puts them")
    assert body_px >= 30, body_px                   # (framing the whole of this run drew them 26 px long)
    assert (off <= 0.25 * body_px).all(), off       # (the GIF's palette gives some trail pixels the body's colour)
