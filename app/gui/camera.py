"""Where the camera goes: a pure fit of the formation or the whole run into the visible part of the page."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core import Preset, Scenario

FOV = math.radians(30.0)
PANEL_PX = 420.0         # the control panel covers about this much of the right side


@dataclass(frozen=True)
class Grid:
    """Ground grid: centre (x, y) m, width m, cell and section sizes m."""
    center: tuple[float, float]
    width: float
    cell: float
    section: float


@dataclass(frozen=True)
class CameraFit:
    """Camera straight above look_at (m) at height m (a hair south, so that 'up' is +y on screen)."""
    look_at: np.ndarray
    height: float
    fov: float
    grid: Grid | None            # a new grid for the whole-run view, None otherwise

    @property
    def position(self) -> np.ndarray:
        """The camera's position, m: above look_at at height, a hair south."""
        return self.look_at + np.array([0.0, -0.01 * self.height, self.height])


def nice(x: float) -> float:
    """The smallest of 1, 2, 5 x 10^k that is at least x (x > 0): a length for a grid cell or a scale bar."""
    base = 10 ** math.floor(math.log10(x))
    return min((m * base for m in (1, 2, 5, 10) if m * base >= x - 1e-12 * base), default=10 * base)


def visible_width(W: float) -> float:
    """The width (px) of the part of a W px wide canvas the control panel leaves visible, on its left."""
    return max(W - PANEL_PX * (W / 1280.0 if W > 1600 else 1.0), W * 0.55)


def leader_path(p: Preset, n: int = 240) -> np.ndarray:
    """The leader's planned path (at most n points, 2) m: its twist's arcs, or its schedule's."""
    P = Scenario.from_preset(p).leader_path()
    idx = np.unique(np.linspace(0, len(P) - 1, min(n, len(P))).round().astype(int))
    return P[idx, :2]


def obstacle_extent(p: Preset) -> np.ndarray:
    """The corners of every obstacle's bounding square, (4 K, 2) m (none without a safety section)."""
    obs = [] if p.safety is None else p.safety.obstacles
    if not obs:
        return np.zeros((0, 2))
    c = np.array([o.center for o in obs], float)
    r = np.array([o.radius for o in obs], float)[:, None]
    return np.vstack([c - r, c + r, c + r * [1, -1], c + r * [-1, 1]])


def fit(p: Preset, kind: str, leader_xy: np.ndarray, poses_xy: np.ndarray, predicted_xy: np.ndarray | None,
        body: float, image_wh: tuple[float, float] = (1280.0, 800.0)) -> CameraFit:
    """kind 'run': the whole (predicted) run and the start; 'formation': the group now and the obstacles;
    'follow': the pattern around the leader now. leader_xy (2,), poses_xy (M, 2), predicted_xy (K, 2)
    all in m; body the body size (m); image_wh the page's canvas in pixels."""
    offs = np.array([f.offset for f in p.followers], float).reshape(-1, 2)
    L = np.asarray(leader_xy, float)
    if kind in ("formation", "follow"):
        pts = [L[None, :], L + offs, np.asarray(poses_xy, float)]     # the slots and where the robots are
        if kind == "formation":
            pts.append(obstacle_extent(p))                             # what the formation must pass
    else:
        pts = [leader_path(p), np.array([f.pose[:2] for f in p.followers], float),
               np.array(p.leader.pose[:2], float) + offs]
        if predicted_xy is not None:
            pts.append(predicted_xy[:: max(1, len(predicted_xy) // 4000)])
    P = np.vstack(pts)
    P = P[np.isfinite(P).all(axis=1)]
    ref = np.asarray(pts[0][0], float)
    P = P[np.abs(P - ref).max(axis=1) < 1e3] if len(P) else P       # a diverged prediction is not framed
    if not len(P):
        P = ref[None, :]
    lo, hi = P.min(axis=0), P.max(axis=0)
    ext = np.maximum(hi - lo, 1.0 if kind == "run" else max(0.6, 6 * body))
    W, H = image_wh
    vis_w = visible_width(W)
    need_h = max(ext[1], ext[0] * H / vis_w) * 1.25
    height = (need_h / 2) / math.tan(FOV / 2)
    cx, cy = (lo + hi) / 2
    shift = (W - vis_w) / 2 * (need_h / H)      # the content's centre in the middle of the visible part
    look = np.array([cx + shift, cy, 0.0])
    grid = None
    if kind == "run":
        cell = nice(max(float(ext.max()), 1e-3) / 10)
        sec = cell * 2
        grid = Grid(center=(round(cx / sec) * sec, round(cy / sec) * sec),
                    width=max(float(ext.max()) * 6, 20 * sec), cell=cell, section=sec)
    return CameraFit(look_at=look, height=height, fov=FOV, grid=grid)


SCALE_PAD_PX = 24.0      # the scale bar's clearance from the visible part's edges, px
SCALE_LABEL_PX = 48.0    # room under the bar for its length ('0.5 m'), px, in presentation mode's size too


def scale_spot(fit: CameraFit, image_wh: tuple[float, float], leader_xy: np.ndarray, points: np.ndarray,
               length: float) -> tuple[float, float]:
    """Where the scale bar's centre goes (x, y) m relative to the leader, for a camera that follows the leader
    (fit, on a canvas of image_wh px): in the visible part's bottom-left or bottom-right corner, or the middle of
    its bottom, or top-left, whichever is clearest of points (n, 2) m (the robots and slots), with room for the
    bar's length label under it (issue 23, item 11: 3 body sizes under the slots, the label was cut off at the
    bottom edge and the bar lay over robots that started below the formation). The bar is length m long."""
    W, H = image_wh
    m_px = 2.0 * fit.height * math.tan(fit.fov / 2) / H          # m per px on the ground
    left = fit.look_at[0] - W / 2 * m_px
    right = left + visible_width(W) * m_px
    bottom, top = fit.look_at[1] - H / 2 * m_px, fit.look_at[1] + H / 2 * m_px
    half, pad = length / 2, SCALE_PAD_PX * m_px
    low = bottom + SCALE_LABEL_PX * m_px + pad               # the label's room under the bar
    cands = np.array([[left + pad + half, low], [right - pad - half, low], [(left + right) / 2, low],
                      [left + pad + half, top - pad]])
    P = np.asarray(points, float).reshape(-1, 2)
    P = P[np.isfinite(P).all(axis=1)]
    if not len(P):
        c = cands[0]
    else:
        # the distance of each point to each candidate bar (a segment of its length), the label's room below
        dx = np.maximum(np.abs(P[None, :, 0] - cands[:, None, 0]) - half, 0.0)
        dy = P[None, :, 1] - cands[:, None, 1]
        dy = np.where(dy < 0, np.maximum(-dy - SCALE_LABEL_PX * m_px, 0.0), dy)
        c = cands[int(np.argmax(np.hypot(dx, dy).min(axis=1)))]
    L = np.asarray(leader_xy, float)
    return float(c[0] - L[0]), float(c[1] - L[1])
