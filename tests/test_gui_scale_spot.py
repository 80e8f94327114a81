"""camera.scale_spot: where the follow view's scale bar goes (issue 23, item 11), checked against hand-computed
corners of the visible part of the canvas."""
from __future__ import annotations

import math

import numpy as np

from app.gui.camera import FOV, SCALE_LABEL_PX, SCALE_PAD_PX, CameraFit, scale_spot, visible_width


def _fit(height: float) -> CameraFit:
    return CameraFit(look_at=np.array([10.0, 20.0, 0.0]), height=height, fov=FOV, grid=None)


def test_bottom_left_when_the_screen_is_empty_there():
    """A canvas of 1600 x 900 seen from a height giving exactly 0.01 m per px: the visible part spans 8 m to the
    left of the look-at point; the bar (1 m) sits 24 px in from the left edge and 24 + 48 px up from the bottom."""
    W, H = 1600.0, 900.0
    h = 0.01 * H / 2 / math.tan(FOV / 2)                # 9 m of ground over 900 px
    leader = np.array([10.0, 20.0])
    pts = np.array([[10.0, 20.0], [10.5, 21.0]])        # the formation in the middle
    x, y = scale_spot(_fit(h), (W, H), leader, pts, 1.0)
    left, bottom = 10.0 - 8.0, 20.0 - 4.5
    assert abs(x - (left + 0.01 * SCALE_PAD_PX + 0.5 - 10.0)) < 1e-9
    assert abs(y - (bottom + 0.01 * (SCALE_PAD_PX + SCALE_LABEL_PX) - 20.0)) < 1e-9


def test_another_corner_when_robots_sit_in_the_bottom_left():
    """Robots near the bottom-left and top-left corners (and the bottom's middle) push the bar to the bottom-right
    corner of the visible part (left of the panel)."""
    W, H = 1600.0, 900.0
    h = 0.01 * H / 2 / math.tan(FOV / 2)
    leader = np.array([10.0, 20.0])
    left, bottom = 2.0, 15.5
    right = left + visible_width(W) * 0.01
    pts = np.array([[left + 0.6, bottom + 0.7], [(left + right) / 2, bottom + 0.7], [10.0, 20.0],
                    [left + 0.6, 24.5 - 0.3]])
    x, y = scale_spot(_fit(h), (W, H), leader, pts, 1.0)
    assert abs(x + 10.0 - (right - 0.01 * SCALE_PAD_PX - 0.5)) < 1e-9
    assert abs(y + 20.0 - (bottom + 0.01 * (SCALE_PAD_PX + SCALE_LABEL_PX))) < 1e-9
