"""Whole runs drawn as thin lines in the scene: the design's predicted run and the kept run (the ghost)."""
from __future__ import annotations

import numpy as np
import viser

from . import look
from .look import LEADER_COLOR

THICKNESS = 2.5          # px of the predicted run at emphasis 1
GHOST_RGB = (150, 150, 150)


class RunPaths:
    """The handles ``prediction`` (the robots' colours, lightened) and ``ghost`` (grey) of one scene."""

    def __init__(self, sc: viser.SceneApi):
        empty = np.zeros((1, 2, 3), np.float32)
        self.prediction = sc.add_line_segments("/prediction", empty, (0, 0, 0), thickness=THICKNESS,
                                               thickness_units="screen", visible=False)
        self.ghost = sc.add_line_segments("/ghost", empty, GHOST_RGB, thickness=2.0, thickness_units="screen",
                                          visible=False)
        self._has_prediction = False

    def set_emphasis(self, factor: float) -> None:
        self.prediction.thickness = THICKNESS * factor

    def show_prediction(self, paths: list[np.ndarray] | None, visible: bool) -> None:
        """The predicted run (M + 1 paths (n, 2) m, the leader last) as thin light lines (paths None: only show
        or hide the one drawn)."""
        if paths is not None:
            cols = [look.lighten(look.color(i), 0.3) for i in range(len(paths) - 1)]
            cols.append(look.lighten(LEADER_COLOR, 0.35))
            seg, cs, ok = look.segments(paths, cols, look.Z_PRED)
            self.prediction.points = seg
            self.prediction.colors = cs
            self._has_prediction = ok
        self.prediction.visible = visible and self._has_prediction

    def show_ghost(self, paths: list[np.ndarray] | None) -> None:
        """The kept run's paths (grey, dashed in the plots), or none."""
        if paths is None:
            self.ghost.visible = False
            return
        seg, cs, ok = look.segments(paths, [GHOST_RGB] * len(paths), look.Z_PRED)
        self.ghost.points = seg
        self.ghost.colors = cs
        self.ghost.visible = ok
