"""The imperfect network in the scene (docs/NETWORK.md): links down this period faded, a range circle
around the selected robot. Its own handles, drawn after SceneView's edges."""
from __future__ import annotations

import numpy as np
import viser

from . import network_look as nl
from .look import Z_EDGE


class NetworkOverlay:
    """Handles: ``range_circle`` (line segments, hidden without a range or a selection)."""

    def __init__(self, scene: viser.SceneApi):
        self.range_circle = scene.add_line_segments("/network/range", nl.circle(np.zeros(2), 1.0, Z_EDGE),
                                                    nl.RANGE_COLOR, thickness=2.0, thickness_units="screen",
                                                    visible=False)

    def show(self, edges, net, poses: np.ndarray, leader: np.ndarray, selected: int, visible: bool) -> None:
        """Fade the arrows (edges: SceneView.edges, in link order) of the links down this period and draw
        the range circle around the selected robot (-1: the leader); net: core.network.Network or None."""
        if net is None or not visible:
            self.range_circle.visible = False
            return
        if edges is not None and len(net.last_delivered) == len(edges.colors) and not net.last_delivered.all():
            edges.colors = nl.faded_colours(edges.colors, net.last_delivered)
        r = net.range
        if r is None:
            self.range_circle.visible = False
            return
        c = np.asarray(leader if selected < 0 or selected >= len(poses) else poses[selected], float)[:2]
        self.range_circle.points = nl.circle(c, float(r), Z_EDGE)
        self.range_circle.visible = True
