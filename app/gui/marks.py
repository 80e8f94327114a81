"""What the scene marks on the ground (issue 23, item 12; issue 21, item 7): the obstacles (a disc under a gizmo
each, named O1..); the contacts, a red dot where each began with its time beside it (at most CONTACT_LABELS
times: the rest are dots), an overlap at the start in a colour of its own, labelled 'start'; and the outlines of
the robots whose cluster's joint safety QP needed slack at the step shown (SlackRings)."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from .labels import LABEL_SCALE, Z_LABEL
from .look import (
    CONTACT_COLOR,
    DISC_F,
    DISC_V,
    GIZMO_PX,
    OBSTACLE_COLOR,
    RING_F,
    RING_V,
    SLACK_COLOR,
    START_CONTACT_COLOR,
    Z_CONTACT,
    Z_OBSTACLE,
    Z_SLOT,
    Z_SLOT_GIZMO,
    linear,
)

CONTACT_LABELS = 12      # contacts whose time is written beside their mark
START_T = 1e-9           # s: a contact found at the first sample (t = 0) was there at the start
SLACK_SCALE = 2.2        # body sizes: the slack outline's scale, outside the red ring (1.7) of an unreachable one


def gizmo(sc: viser.SceneApi, name: str, xy, z: float, visible: bool = True) -> viser.TransformControlsHandle:
    """A drag handle (XY translation only, GIZMO_PX on screen) at xy (m), height z (m)."""
    return sc.add_transform_controls(name, scale=GIZMO_PX, fixed=True, active_axes=(True, True, False),
                                     disable_rotations=True, disable_axes=True, depth_test=False, line_width=3.0,
                                     visible=visible, position=(float(xy[0]), float(xy[1]), z))


@dataclass
class ObstacleNodes:
    """One obstacle's handles: the gizmo that drags it, its disc and its name. The disc and the name are not the
    gizmo's children: viser's client unmounts a hidden gizmo's children, so outside 'Obstacles' drag mode no
    obstacle was drawn at all."""
    gizmo: viser.TransformControlsHandle
    disc: viser.MeshHandle
    label: viser.LabelHandle


class Obstacles:
    """The obstacles' nodes (``nodes``); bind(gizmo, obstacle) wires a gizmo's drags."""

    def __init__(self, sc: viser.SceneApi, bind: Callable[[viser.TransformControlsHandle, int], None]):
        self.sc = sc
        self._bind = bind
        self.nodes: list[ObstacleNodes] = []

    def show(self, obs: list, dragging: bool, held: set[tuple[str, int | None]]) -> None:
        """The obstacles obs (core's Obstacle: center m, radius m); their gizmos shown when dragging them, those
        the mouse holds left where the mouse has them."""
        if len(obs) != len(self.nodes):
            for o in self.nodes:
                for h in (o.gizmo, o.disc, o.label):
                    h.remove()
            self.nodes = []
            for k, ob in enumerate(obs):
                g = gizmo(self.sc, f"/obstacles/O{k + 1}", ob.center, Z_SLOT_GIZMO, visible=dragging)
                disc = self.sc.add_mesh_simple(f"/obstacle_discs/O{k + 1}", DISC_V, DISC_F, color=OBSTACLE_COLOR,
                                               side="double", opacity=0.85, scale=ob.radius)
                label = self.sc.add_label(f"/obstacle_names/O{k + 1}", f"O{k + 1}", anchor="center-center",
                                          font_screen_scale=LABEL_SCALE * 0.8)
                self._bind(g, k)
                self.nodes.append(ObstacleNodes(g, disc, label))
        for k, (ob, nodes) in enumerate(zip(obs, self.nodes, strict=True)):
            if ("obstacle", k) not in held:
                nodes.gizmo.position = (ob.center[0], ob.center[1], Z_SLOT_GIZMO)
            nodes.disc.position = (ob.center[0], ob.center[1], Z_OBSTACLE)
            nodes.label.position = (ob.center[0], ob.center[1], Z_LABEL)
            nodes.disc.scale = ob.radius
            nodes.gizmo.visible = dragging


class ContactMarks:
    """A red dot (``dots``, one point cloud) where each contact began and its time (``times``, labels)."""

    def __init__(self, sc: viser.SceneApi):
        self.sc = sc
        self.dots = sc.add_point_cloud("/contacts", np.zeros((1, 3), np.float32), CONTACT_COLOR, point_size=0.04,
                                       point_shape="circle", precision="float32", visible=False)
        self.times: list[viser.LabelHandle] = []
        self.shown = 0                          # how many of times are in use

    def show(self, points: np.ndarray | None, times: np.ndarray | None, size: float) -> None:
        """Marks at points (n, 2) m where contacts began at times (n,) s (None or empty: none); size the body size
        (m) the dots scale with."""
        n = 0 if points is None else len(points)
        if not n or points is None:
            self.shown = 0
            if self.dots.visible:
                self.dots.visible = False
            for lab in self.times:
                lab.visible = False
            return
        t = np.zeros(n) if times is None else np.asarray(times, float)
        self.dots.points = np.c_[points, np.full(n, Z_CONTACT)].astype(np.float32)
        self.dots.colors = np.where((t <= START_T)[:, None], START_CONTACT_COLOR, CONTACT_COLOR).astype(np.uint8)
        self.dots.point_size = float(max(0.6 * size, 0.03))
        self.dots.visible = True
        k = self.shown = min(n, CONTACT_LABELS)
        while len(self.times) < k:
            self.times.append(self.sc.add_label(f"/contacts_at/c{len(self.times)}", "", anchor="center-left",
                                                font_screen_scale=LABEL_SCALE * 0.8, position=(0, 0, Z_LABEL)))
        for i, lab in enumerate(self.times):
            if i >= k:
                lab.visible = False
                continue
            text = "start" if t[i] <= START_T else f"{t[i]:.1f} s"
            if lab.text != text:
                lab.text = text
            lab.position = (float(points[i, 0] + 0.45 * size), float(points[i, 1]), Z_LABEL)
            lab.visible = True


class SlackRings:
    """Outlines (SLACK_COLOR rings, one batched mesh ``rings`` under /slots) around the followers whose cluster
    needed slack in its joint safety QP (core.safety_joint) at the step shown."""

    def __init__(self, sc: viser.SceneApi):
        self.sc = sc
        self.rings: viser.BatchedMeshHandle | None = None
        self.mask = np.zeros(0, bool)           # the followers outlined now (M,)
        self._size = 0.0

    def rebuild(self, rel: np.ndarray, size: float) -> None:
        """M followers' rings (hidden) at rel (M, 2) m relative to /slots; size the body size, m."""
        if self.rings is not None:
            self.rings.remove()
        M = len(rel)
        self.rings = self.sc.add_batched_meshes_simple(
            "/slots/slack", RING_V, RING_F, batched_wxyzs=np.tile(np.array([1.0, 0, 0, 0], np.float32), (M, 1)),
            batched_positions=self._z(rel), batched_scales=np.zeros(M, np.float32),
            batched_colors=linear(np.tile(SLACK_COLOR, (M, 1))), side="double", cast_shadow=False,
            receive_shadow=False, visible=False)
        self.mask, self._size = np.zeros(M, bool), size

    @staticmethod
    def _z(rel: np.ndarray) -> np.ndarray:
        return np.c_[rel, np.full(len(rel), Z_SLOT + 0.002)].astype(np.float32)

    def show(self, mask: np.ndarray, rel: np.ndarray, size: float) -> None:
        """Outline the followers mask (M,) bool, at rel (M, 2) m relative to /slots; size the body size, m."""
        mask = np.asarray(mask, bool)
        r = self.rings
        if r is None or len(mask) != len(self.mask) or (np.array_equal(mask, self.mask) and size == self._size):
            return
        if mask.any():
            r.batched_positions = self._z(rel)
        r.batched_scales = np.where(mask, SLACK_SCALE * size, 0.0).astype(np.float32)
        r.visible = bool(mask.any())
        self.mask, self._size = mask.copy(), size

    def follow(self, rel: np.ndarray) -> None:
        """The rings shown under their robots at rel (M, 2) m relative to /slots."""
        if self.rings is not None and self.rings.visible and len(rel) == len(self.mask):
            self.rings.batched_positions = self._z(rel)
