"""The scene's scale bar: a dark segment of a nice length under /slots and its length as a label (issue 23,
item 11). It either travels with the formation (placed relative to the leader: the Follow view) or stays put
in the world (a camera that stays put: the Whole-run and Formation views), sent again relative to /slots
whenever /slots moves."""
from __future__ import annotations

import numpy as np
import viser

from . import look
from .labels import Names


class ScaleBar:
    """The bar's handle (``handle``, under /slots) and its label (``names.scale``)."""

    def __init__(self, scene: viser.SceneApi, names: Names):
        self.handle = scene.add_line_segments("/slots/scale", np.zeros((1, 2, 3), np.float32), (30, 30, 30),
                                              thickness=4.0, thickness_units="screen")
        self._names = names
        self._world: np.ndarray | None = None   # its fixed place in the world (m), if it has one
        self._length = 0.0

    def show(self, length: float, root: np.ndarray, below: float, at: tuple[float, float] | None = None,
             world: tuple[float, float] | None = None) -> None:
        """length m long; below m under the leader, or centred at (x, y) m relative to the leader (at), or at
        (x, y) m in the world (world), where it stays; root (2,) m: where /slots is now."""
        self._length = length
        fixed = self._world = None if world is None else np.asarray(world, float)
        if fixed is not None:
            self._names.show_scale(f"{length:g} m", (0.0, 0.0), (float(fixed[0]), float(fixed[1]) - 0.02))
            x, y = fixed - root
        else:
            x, y = (0.0, -below) if at is None else at
        self._draw(x, y)

    def follow(self, root: np.ndarray) -> None:
        """/slots moved to root (2,) m: a bar fixed in the world is drawn again relative to it."""
        if self._world is not None:
            self._draw(*(self._world - root))

    def _draw(self, x: float, y: float) -> None:
        z, half = look.Z_EDGE, self._length / 2
        self.handle.points = np.array([[[x - half, y, z], [x + half, y, z]]], np.float32)
        if self._world is None:
            self._names.show_scale(f"{self._length:g} m", (x, y - 0.02))
