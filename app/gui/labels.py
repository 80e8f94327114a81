"""The scene's names: R1..RM, L and the scale bar's length, as labels in world coordinates under /labels, a
frame that never moves (issue 23, item 9).

viser 1.1.1's client places a label from its parent's world matrix as of the frame before (LabelRenderer reads
``matrixWorld`` before three.js updates it in the render), so a label under /slots, the frame at the leader,
was drawn where the formation had been in the first frame after every move: while playing the names trailed
their robots by a frame, seconds on a starved machine. Under a frame that never moves a label's place is its
own position, applied in the frame its message arrives, the frame the bodies move in. The price: a name is
sent whenever its robot moved LABEL_TOL body sizes in the world (about M + 1 messages a frame while the
formation travels), where under /slots it was sent only when the robot moved relative to the leader.
"""
from __future__ import annotations

from typing import Literal

import numpy as np
import viser

Anchor = Literal["top-center", "bottom-center", "center-right", "center-left"]

LABEL_SCALE = 1.25       # font_screen_scale at emphasis 1 (12 px * this)
LABEL_TOL = 0.15         # body sizes a name moves before it is sent again (about a pixel or two)
Z_LABEL = 0.05           # m
UP = 0.55                # body sizes from a follower's centre to the bottom of its name
LEADER_OUT = 0.65        # body sizes from the leader's centre to the edge of its name

# the leader's name beside it, on the side the slots leave freest: (direction (unit xy), the label's anchor)
_SIDES: tuple[tuple[tuple[float, float], Anchor], ...] = (
    ((0.0, -1.0), "top-center"), ((0.0, 1.0), "bottom-center"), ((-1.0, 0.0), "center-right"),
    ((1.0, 0.0), "center-left"))


def font_scale(emphasis: float) -> float:
    """A name's font_screen_scale at the scene's emphasis (presentation mode: larger)."""
    return LABEL_SCALE * (1 + (emphasis - 1) * 1.5)


def leader_side(offsets: np.ndarray) -> int:
    """Which of _SIDES the leader's name takes: the one furthest in angle from every slot's direction, offsets
    (M, 2) m relative to the leader (the pinning arrows leave the leader towards the slots); below on a tie."""
    off = np.asarray(offsets, float).reshape(-1, 2)
    off = off[np.hypot(off[:, 0], off[:, 1]) > 1e-9]
    if not len(off):
        return 0
    u = off / np.hypot(off[:, 0], off[:, 1])[:, None]
    d = np.array([s[0] for s in _SIDES])
    clearance = np.arccos(np.clip(d @ u.T, -1.0, 1.0)).min(axis=1)
    return int(np.argmax(clearance > clearance.max() - 1e-9))


class Names:
    """The labels ``robots`` (R1..RM), ``leader`` (L) and ``scale`` (the scale bar's length) of one scene."""

    def __init__(self, sc: viser.SceneApi):
        self.sc = sc
        self.root = sc.add_frame("/labels", show_axes=False)
        self.leader = sc.add_label("/labels/L", "L", anchor="top-center", font_screen_scale=LABEL_SCALE,
                                   position=(0.0, 0.0, Z_LABEL))
        self.scale = sc.add_label("/labels/scale", "", anchor="top-center", font_screen_scale=LABEL_SCALE,
                                  position=(0.0, 0.0, Z_LABEL))
        self.robots: list[viser.LabelHandle] = []
        self._xy = np.zeros((0, 2))            # the robots' centres (M + 1, 2) m the names were last put at
        self._size = 0.0
        self._side = 0
        self._scale_at = np.zeros(2)           # the scale label's place relative to the leader, m
        self._scale_world: np.ndarray | None = None   # or its fixed place in the world, m

    def set_emphasis(self, factor: float) -> None:
        for lab in [self.leader, self.scale, *self.robots]:
            lab.font_screen_scale = font_scale(factor)

    def rebuild(self, M: int, emphasis: float) -> None:
        """M followers' names (the old ones removed)."""
        for lab in self.robots:
            lab.remove()
        self.robots = [self.sc.add_label(f"/labels/R{i + 1}", f"R{i + 1}", anchor="bottom-center",
                                         font_screen_scale=font_scale(emphasis), position=(0.0, 0.0, Z_LABEL))
                       for i in range(M)]
        self._xy = np.zeros((0, 2))

    def set_layout(self, offsets: np.ndarray, size: float) -> None:
        """The leader's name on the freest side of its slots (offsets (M, 2) m); size the body size, m."""
        side = leader_side(offsets)
        if side != self._side or size != self._size:
            self._side, self._size = side, size
            self.leader.anchor = _SIDES[side][1]
            if len(self._xy):
                self.place(self._xy, exact=True)

    def anchors(self, xy: np.ndarray) -> np.ndarray:
        """Where the names are anchored (M + 1, 2) m for robot centres xy (M + 1, 2) m, the leader last."""
        s = self._size
        a = np.asarray(xy, float) + np.array([0.0, UP * s])
        a[-1] = np.asarray(xy, float)[-1] + LEADER_OUT * s * np.asarray(_SIDES[self._side][0])
        return a

    def place(self, xy: np.ndarray, exact: bool = False) -> None:
        """The names of robots at xy (M + 1, 2) m in the world, the leader last; only those whose robot moved more
        than LABEL_TOL body sizes since they were last put (every one with exact=True)."""
        xy = np.asarray(xy, float)
        if len(xy) != len(self.robots) + 1:
            return
        if exact or len(self._xy) != len(xy):
            moved = np.ones(len(xy), bool)
        else:
            moved = np.abs(xy - self._xy).max(axis=1) > max(LABEL_TOL * self._size, 1e-12)
        if not moved.any():
            return
        a = self.anchors(xy)
        labels = [*self.robots, self.leader]
        for i in np.flatnonzero(moved).tolist():
            labels[i].position = (float(a[i, 0]), float(a[i, 1]), Z_LABEL)
        self._xy = np.where(moved[:, None], xy, self._xy) if len(self._xy) == len(xy) else xy.copy()
        if moved[-1]:
            self._place_scale()

    def show_scale(self, text: str, at: tuple[float, float], world: tuple[float, float] | None = None) -> None:
        """The scale bar's length as text, at (x, y) m relative to the leader, or (world) at (x, y) m in the
        world, where it stays."""
        self._scale_at = np.asarray(at, float)
        self._scale_world = None if world is None else np.asarray(world, float)
        if self.scale.text != text:
            self.scale.text = text
        self._place_scale()

    def _place_scale(self) -> None:
        if self._scale_world is not None:
            p = self._scale_world
        elif len(self._xy):
            p = self._xy[-1] + self._scale_at
        else:
            return
        pos = (float(p[0]), float(p[1]), Z_LABEL)
        if tuple(self.scale.position) != pos:
            self.scale.position = pos

    def mark(self, bad: np.ndarray) -> None:
        """'(!)' after the names of the followers bad (M,) bool."""
        for i, lab in enumerate(self.robots):
            text = f"R{i + 1} (!)" if bad[i] else f"R{i + 1}"
            if lab.text != text:
                lab.text = text


# ------------------------------------------------------------------ labels that do not pile up (issue 23, item 11)

LABEL_PX = 12.0          # px of a label's line at font_screen_scale 1 (viser 1.1.1's labels)
DECLUTTER_UP_TO = 60     # labels beyond this many are not sorted out (a frame's cost grows with their square)
# where each anchor puts the box relative to its point: (x from, y from) in box widths / heights (y up)
_BOX_AT = {"top-center": (-0.5, -1.0), "bottom-center": (-0.5, 0.0), "center-left": (0.0, -0.5),
           "center-right": (-1.0, -0.5), "top-left": (0.0, -1.0), "center-center": (-0.5, -0.5)}


def label_box(xy, text: str, anchor: str, scale: float, m_px: float) -> np.ndarray:
    """The box (x0, y0, x1, y1) m on the ground a label takes: anchored at xy (m), text in a line LABEL_PX * scale
    px high (with its padding), about 0.62 of that per character; m_px metres per pixel."""
    h = 1.35 * LABEL_PX * scale * m_px
    w = (0.62 * len(text) + 0.6) * LABEL_PX * scale * m_px
    fx, fy = _BOX_AT.get(anchor, (-0.5, -0.5))
    x0, y0 = float(xy[0]) + fx * w, float(xy[1]) + fy * h
    return np.array([x0, y0, x0 + w, y0 + h])


def free_of_each_other(boxes: np.ndarray) -> np.ndarray:
    """Which of the boxes (n, 4) (x0, y0, x1, y1) to show (n,) bool: in their order, each one that overlaps
    none of those kept before it (the first ones win)."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    over = ((b[:, None, 0] < b[None, :, 2]) & (b[None, :, 0] < b[:, None, 2])
            & (b[:, None, 1] < b[None, :, 3]) & (b[None, :, 1] < b[:, None, 3]))
    keep = np.zeros(len(b), bool)
    for i in range(len(b)):
        keep[i] = not (over[i, :i] & keep[:i]).any()
    return keep


def declutter(labels: list[viser.LabelHandle], m_px: float | None) -> None:
    """Show of labels (in order of importance) those whose boxes are free of the ones before; hide the others
    (m_px: metres per pixel on the ground now; None: show them all). Only changed visibilities are sent."""
    if m_px is None or len(labels) > DECLUTTER_UP_TO:
        keep = np.ones(len(labels), bool)
    else:
        boxes = np.array([label_box(lab.position, lab.text, lab.anchor, lab.font_screen_scale, m_px)
                          for lab in labels]).reshape(-1, 4)
        keep = free_of_each_other(boxes)
    for lab, k in zip(labels, keep.tolist(), strict=True):
        if lab.visible != k:
            lab.visible = k
