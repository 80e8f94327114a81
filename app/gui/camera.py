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
    vis_w = max(W - PANEL_PX * (W / 1280.0 if W > 1600 else 1.0), W * 0.55)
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
