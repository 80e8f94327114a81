"""The robots' trails in the scene: whole pieces of PIECE samples frozen (each sent once, removed when it
leaves the record's window) and a head of fixed size, the only part resent as the run goes on (issue 11)."""
from __future__ import annotations

import numpy as np
import viser

from . import look

PIECE = 25               # samples per frozen trail piece
THICKNESS = 3.5          # px at emphasis 1


class Trails:
    """The /trails frame of one tab: frozen pieces /trails/piece{c} (samples c PIECE .. (c + 1) PIECE) and the
    head /trails/head (the samples since the last whole piece, always PIECE segments)."""

    def __init__(self, scene: viser.SceneApi):
        self.sc = scene
        self.root = scene.add_frame("/trails", show_axes=False)
        self.head = scene.add_line_segments("/trails/head", np.zeros((1, 2, 3), np.float32), (0, 0, 0),
                                            thickness=THICKNESS, thickness_units="screen", visible=False)
        self.pieces: dict[int, viser.LineSegmentsHandle] = {}
        self._run: object = None
        self._thickness = THICKNESS

    def set_emphasis(self, factor: float) -> None:
        """Lines factor times thicker."""
        self._thickness = THICKNESS * factor
        self.head.thickness = self._thickness
        for piece in self.pieces.values():
            piece.thickness = self._thickness

    def clear(self) -> None:
        """Remove every frozen piece (a new run, a new team)."""
        for piece in self.pieces.values():
            piece.remove()
        self.pieces = {}
        self._run = None

    def show(self, window: tuple[int, np.ndarray] | None, run: object = None) -> None:
        """Trails from window = (index of its first sample, positions (n, M + 1, 2) m, the leader last) of the
        run ``run``, or hide them (None)."""
        if window is None:
            if self.root.visible:
                self.root.visible = False
            return
        k0, xy = window
        if run is not self._run or (self.pieces and len(next(iter(self.pieces.values())).colors)
                                    != xy.shape[1] * PIECE):
            self.clear()
            self._run = run
        P = PIECE
        k1 = k0 + len(xy) - 1
        first, end = -(-k0 // P), k1 // P          # pieces first .. end - 1 lie wholly inside the window
        cols = look.robot_colors(xy.shape[1] - 1)
        for c in [c for c in self.pieces if not first <= c < end]:
            self.pieces.pop(c).remove()
        for c in range(first, end):
            if c not in self.pieces:
                seg, cs = look.polyline_segments(xy[c * P - k0:(c + 1) * P - k0 + 1], cols, look.Z_TRAIL)
                self.pieces[c] = self.sc.add_line_segments(f"/trails/piece{c}", seg, cs, thickness=self._thickness,
                                                           thickness_units="screen")
        head = xy[max(end * P, k0) - k0:]
        if len(head) < P + 1:                      # a fixed size: the colours never change, only the points
            head = np.concatenate([head, np.repeat(head[-1:], P + 1 - len(head), axis=0)])
        seg, cs = look.polyline_segments(head, cols, look.Z_TRAIL)
        self.head.points = seg
        if len(self.head.colors) != len(cs):
            self.head.colors = cs
        if not self.head.visible:
            self.head.visible = True
        if not self.root.visible:
            self.root.visible = True
