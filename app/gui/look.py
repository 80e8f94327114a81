"""How the scene looks: colours, meshes, heights and sizes (numpy only, no viser)."""
from __future__ import annotations

import math

import numpy as np

from core import Preset

RGB = tuple[int, int, int]

PALETTE: tuple[RGB, ...] = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75),
                            (227, 119, 194), (188, 189, 34), (23, 190, 207), (0, 90, 160), (200, 100, 0),
                            (0, 120, 60), (110, 60, 170))
LEADER_COLOR: RGB = (45, 45, 45)
WARN_COLOR: RGB = (220, 20, 30)
_PALETTE = np.array(PALETTE, np.uint8)          # the same colours as arrays, for batched drawing
_LEADER = np.array(LEADER_COLOR, np.uint8)

# heights (m) that keep the flat layers in order when seen from above
Z_PRED, Z_TRAIL, Z_SLOT, Z_EDGE, Z_BODY = 0.001, 0.002, 0.004, 0.012, 0.01
Z_OBSTACLE, Z_DISC, Z_CONTACT = 0.0005, 0.003, 0.016
OBSTACLE_COLOR: RGB = (110, 110, 120)
CONTACT_COLOR: RGB = (230, 0, 20)
START_CONTACT_COLOR: RGB = (220, 0, 220)   # an overlap at the start: a fault of the design's starts, not of the run
SLACK_COLOR: RGB = (15, 15, 15)            # the outline of a robot whose cluster's safety QP needed slack
Z_SLOT_GIZMO = 0.30
BODY_THICK = 0.15       # a body's height in body sizes (the arrowhead mesh)
GIZMO_PX = 60.0
LABELS_UP_TO = 20       # exported replays and animations name the robots only up to this many followers


def start_gizmo_z(size: float) -> float:
    """Height (m) of the start-pose handles over bodies of size m (the leader's 1.15 times larger): just above the
    tallest body's top, so that the body does not take the handle's clicks (viser-notes G1), and no higher: seen
    in perspective a handle 0.34 m up was drawn up to 90 px off its robot near the screen's edges (issue 23,
    item 13)."""
    return Z_BODY + BODY_THICK * 1.15 * size + 0.005


def disc_lift(size: float) -> float:
    """How high (m) the bodies' discs are lifted over Z_DISC, for bodies of size m: just above the tallest
    arrowhead's top, so that an arrowhead larger than the body does not hide it (issue 23, item 12: under
    the arrowheads only faint rims showed, often none); the arrowhead's tip and wings still show the heading.
    Below the start-pose handles (start_gizmo_z)."""
    return Z_BODY + BODY_THICK * 1.15 * size + 0.002 - Z_DISC


def color(i: int) -> RGB:
    """Follower i's colour (0-based)."""
    return PALETTE[i % len(PALETTE)]


def css(c: RGB) -> str:
    """An RGB colour as CSS text."""
    return f"rgb({c[0]},{c[1]},{c[2]})"


def lighten(c: RGB, f: float = 0.55) -> RGB:
    """c moved a fraction f towards white."""
    r, g, b = (int(round(x + (255 - x) * f)) for x in c)
    return r, g, b


def yaw_wxyz(theta: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by theta rad about +z."""
    return math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2)


def yaw_wxyzs(theta: np.ndarray) -> np.ndarray:
    """Quaternions (n, 4) float32 (w, x, y, z) of rotations by theta (n,) rad about +z."""
    h = 0.5 * np.asarray(theta, float)
    return np.c_[np.cos(h), np.zeros((len(h), 2)), np.sin(h)].astype(np.float32)


def _arrow_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A flat arrowhead of unit length pointing +x (heading), 0.15 thick."""
    outline = np.array([[0.6, 0.0], [-0.4, 0.42], [-0.18, 0.0], [-0.4, -0.42]])
    h = BODY_THICK
    v = np.vstack([np.c_[outline, np.zeros(4)], np.c_[outline, np.full(4, h)]]).astype(np.float32)
    faces = [[4, 5, 6], [4, 6, 7], [0, 2, 1], [0, 3, 2]]
    for a in range(4):
        b = (a + 1) % 4
        faces += [[a, b, b + 4], [a, b + 4, a + 4]]
    return v, np.array(faces, dtype=np.uint32)


def _ring_mesh(r_in: float = 0.42, r_out: float = 0.55, n: int = 40) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    v = np.vstack([np.c_[r_in * np.cos(a), r_in * np.sin(a), np.zeros(n)],
                   np.c_[r_out * np.cos(a), r_out * np.sin(a), np.zeros(n)]]).astype(np.float32)
    k = np.arange(n)
    k2 = (k + 1) % n
    f = np.stack([np.c_[k, n + k, n + k2], np.c_[k, n + k2, k2]], axis=1).reshape(-1, 3)
    return v, f.astype(np.uint32)


def _disc_mesh(n: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A flat disc of radius 1 (scaled to a body's or an obstacle's radius, m)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    v = np.vstack([[0.0, 0.0, 0.0], np.c_[np.cos(a), np.sin(a), np.zeros(n)]]).astype(np.float32)
    k = np.arange(n)
    return v, np.c_[np.zeros(n, int), 1 + k, 1 + (k + 1) % n].astype(np.uint32)


ARROW_V, ARROW_F = _arrow_mesh()
RING_V, RING_F = _ring_mesh()
DISC_V, DISC_F = _disc_mesh()


def robot_colors(M: int) -> np.ndarray:
    """The followers' colours, then the leader's: (M + 1, 3) uint8."""
    return np.vstack([_PALETTE[np.arange(M) % len(PALETTE)], _LEADER[None]])


def disc_colors(M: int) -> np.ndarray:
    """The bodies' discs (their true extent), followers then the leader: (M + 1, 3) uint8, each follower's colour
    darkened and the leader's dark grey (lighter than its arrowhead as lit), drawn opaque over the arrowheads
    (disc_lift), so that a body stands out from the ground (issue 23, item 12: at opacity 0.3 under the
    arrowheads they were faint light rims)."""
    c = np.round(robot_colors(M) * 0.55).astype(np.uint8)
    c[-1] = 70
    return c


def linear(colors: np.ndarray | RGB) -> np.ndarray:
    """sRGB colours (n, 3) or (3,) uint8 as the linear values viser's batched meshes expect for their
    per-instance colours (given as they are, a batched body is drawn much paler than a single mesh)."""
    c = np.asarray(colors, float) / 255.0
    return np.round(255.0 * c ** 2.2).astype(np.uint8)


def body_size(p: Preset) -> float:
    """Body length (m) from the pattern's smallest spacing (slots and the leader)."""
    offs = np.array([f.offset for f in p.followers], float).reshape(-1, 2)
    pts = np.vstack([np.zeros((1, 2)), offs])
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    d = d[np.triu_indices(len(pts), 1)]
    d = d[d > 1e-6]
    dmin = float(d.min()) if len(d) else 0.5
    return float(np.clip(0.55 * dmin, 0.04, 0.6))


def segments(paths: list[np.ndarray], cols: list[RGB], z: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """Polylines (each (K, 2) m) to line segments (S, 2, 3) float32 and colours (S, 2, 3) uint8; the flag
    says whether there is anything to draw (else one dummy segment)."""
    segs, cs = [], []
    for pth, c in zip(paths, cols, strict=True):
        if len(pth) < 2:
            continue
        p3 = np.c_[pth, np.full(len(pth), z)]
        s = np.stack([p3[:-1], p3[1:]], axis=1)
        segs.append(s)
        cs.append(np.broadcast_to(np.array(c, np.uint8), s.shape))
    if not segs:
        return np.zeros((1, 2, 3), np.float32), np.zeros((1, 2, 3), np.uint8), False
    return np.concatenate(segs).astype(np.float32), np.concatenate(cs), True


def polyline_segments(xy: np.ndarray, cols: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """Paths xy (n, R, 2) m (n >= 2 samples of R robots) to line segments ((n - 1) R, 2, 3) float32, robot by
    robot, and their colours ((n - 1) R, 2, 3) uint8 from cols (R, 3)."""
    n, R = xy.shape[:2]
    seg = np.empty((R, n - 1, 2, 3), np.float32)
    path = np.swapaxes(xy, 0, 1)
    seg[:, :, 0, :2], seg[:, :, 1, :2], seg[:, :, :, 2] = path[:, :-1], path[:, 1:], z
    cs = np.broadcast_to(np.asarray(cols, np.uint8)[:, None, None, :], (R, n - 1, 2, 3))
    return seg.reshape(-1, 2, 3), np.ascontiguousarray(cs.reshape(-1, 2, 3))


def edge_arrows(A: np.ndarray, B: np.ndarray, xy: np.ndarray, leader_xy: np.ndarray,
                size: float) -> tuple[np.ndarray, np.ndarray]:
    """Arrows j -> i for every edge A[i, j] > 0 and L -> i for B[i] > 0, shortened to clear the bodies
    and moved aside when the edge goes both ways. xy (M, 2), leader_xy (2,) m. Returns points (E, 2, 3)
    float32 and colours (E, 3) uint8 (the sender's colour)."""
    i, j = np.nonzero(A > 0)
    pin = np.flatnonzero(B > 0)
    src = np.vstack([xy[j], np.broadcast_to(leader_xy, (len(pin), 2))])
    dst = np.vstack([xy[i], xy[pin]])
    both = np.r_[A[j, i] > 0, np.zeros(len(pin), bool)]
    d = dst - src
    n = np.hypot(d[:, 0], d[:, 1])
    u = np.where(n[:, None] < 1e-9, [1.0, 0.0], d / np.maximum(n, 1e-12)[:, None])
    r = np.minimum(0.55 * size, 0.3 * n)[:, None]
    perp = np.c_[u[:, 1], -u[:, 0]] * np.where(both, 0.18 * size, 0.0)[:, None]
    pts = np.zeros((len(src), 2, 3), np.float32)
    pts[:, 0, :2] = src + u * r + perp
    pts[:, 1, :2] = dst - u * r + perp
    pts[:, :, 2] = Z_EDGE
    cols = np.vstack([_PALETTE[j % len(PALETTE)], np.broadcast_to(_LEADER, (len(pin), 3))])
    return pts, cols
