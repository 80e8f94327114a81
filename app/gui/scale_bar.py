"""The scene's scale bar: a dark segment of a nice length and its length as a label (issue 23, item 11).

It either travels with the formation (the Follow view: ``handle``, under /slots, placed relative to the
leader) or stays put in the world (the Whole-run and Formation views, whose camera stays put: ``fixed``, a
node of its own at the scene's root, in the corner clearest of the run's path). The fixed bar is sent once,
when the view is fitted, and never while the formation moves: drawn under /slots it had to be sent again
relative to /slots on every move of the leader, a message more in every frame of a playing run.
"""
from __future__ import annotations

import numpy as np
import viser

from . import look
from .labels import Names

_COLOR = (30, 30, 30)


class ScaleBar:
    """The travelling bar ``handle`` (under /slots), the world-fixed bar ``fixed`` (/scale), one of them shown,
    and their label (``names.scale``)."""

    def __init__(self, scene: viser.SceneApi, names: Names):
        zero = np.zeros((1, 2, 3), np.float32)
        self.handle = scene.add_line_segments("/slots/scale", zero, _COLOR, thickness=4.0, thickness_units="screen")
        self.fixed = scene.add_line_segments("/scale", zero, _COLOR, thickness=4.0, thickness_units="screen",
                                             visible=False)
        self._names = names

    def show(self, length: float, below: float, at: tuple[float, float] | None = None,
             world: tuple[float, float] | None = None) -> None:
        """length m long, centred below m under the leader, or at (x, y) m relative to the leader (at): it
        travels with the formation; or at (x, y) m in the world (world), where it stays."""
        text = f"{length:g} m"
        if world is None:
            x, y = (0.0, -below) if at is None else at
            self.handle.points = _segment(x, y, length)
            self._names.show_scale(text, (x, y - 0.02))
        else:
            x, y = world
            self.fixed.points = _segment(x, y, length)
            self._names.show_scale(text, (0.0, 0.0), (x, y - 0.02))
        if self.fixed.visible != (world is not None):
            self.fixed.visible = world is not None
            self.handle.visible = world is None

    def ends(self, root: np.ndarray) -> np.ndarray:
        """The shown bar's two ends in the world, (2, 3) m; root (2,) m: where /slots is."""
        if self.fixed.visible:
            return np.asarray(self.fixed.points, float)[0]
        return np.asarray(self.handle.points, float)[0] + np.r_[np.asarray(root, float)[:2], 0.0]


def _segment(x: float, y: float, length: float) -> np.ndarray:
    """A horizontal bar length m long centred at (x, y) m, just above the ground, (1, 2, 3) float32."""
    z, half = look.Z_EDGE, length / 2
    return np.array([[[x - half, y, z], [x + half, y, z]]], np.float32)
