"""The shared files' view of a run (GIF, MP4, replay page): the formation followed, as the designer's default
Follow-leader view shows it, not the whole run (where the formation was a few pixels and its names ~10 px).

The view keeps one size for the whole run and moves with the leader: centred at leader + ``offset``, it holds
the leader, the pattern's slots and every follower relative to the leader over the run; a follower that runs
away (farther than ``RUNAWAY`` times the start's reach) is let go, as the page's Follow view lets it go.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MARGIN = 1.25        # the view is this much larger than what it holds (camera.fit's margin)
RUNAWAY = 3.0        # relative positions beyond this many times the start's reach are not framed


@dataclass(frozen=True)
class Follow:
    """A view that follows the leader: its centre at leader + offset (2,) m, half_w x half_h m on the ground."""
    offset: np.ndarray
    half_w: float
    half_h: float

    def center(self, leader_xy: np.ndarray) -> np.ndarray:
        """The view's centre (..., 2) m for the leader at leader_xy (..., 2) m."""
        return np.asarray(leader_xy, float)[..., :2] + self.offset


def follow(poses: np.ndarray, leader: np.ndarray, offsets: np.ndarray, body: float,
           size_wh: tuple[float, float], also: np.ndarray | None = None) -> Follow:
    """The Follow view of a run: poses (K+1, M, 3) and leader (K+1, 3) [m, m, rad], the slots' offsets (M, 2) m,
    the body size m, the picture's size_wh (W, H) px (its aspect); also (n, 2) m: more points relative to the
    leader to hold (a scale bar travelling with it). At least 6 bodies (0.6 m) across."""
    rel = np.asarray(poses, float)[:, :, :2] - np.asarray(leader, float)[:, None, :2]      # (K+1, M, 2)
    start = np.vstack([np.zeros((1, 2)), np.asarray(offsets, float).reshape(-1, 2), rel[0],
                       np.zeros((0, 2)) if also is None else np.asarray(also, float).reshape(-1, 2)])
    start = start[np.isfinite(start).all(axis=1)]
    reach = float(np.abs(start).max(initial=0.0))
    pts = np.vstack([start, rel.reshape(-1, 2)])
    pts = pts[np.isfinite(pts).all(axis=1)]
    pts = pts[np.abs(pts).max(axis=1) <= max(RUNAWAY * reach, 1.0)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext = np.maximum(hi - lo, max(0.6, 6 * body)) * MARGIN
    W, H = size_wh
    half_h = max(float(ext[1]), float(ext[0]) * H / W) / 2
    return Follow(offset=(lo + hi) / 2, half_w=half_h * W / H, half_h=half_h)
