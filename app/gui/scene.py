"""The 3D scene of one tab: built once per robot count, then only the handles' properties change.

Top-down: grid in metres, oriented bodies R1..RM and the leader, slot gizmos under /slots (which sits
at the leader), start-pose gizmos, edge arrows j -> i, trails and the predicted run as line segments;
with a safety section the bodies' true extent as discs (one batched mesh), the obstacles (a disc under
a gizmo each) and the contacts as red marks.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from core import Preset

from . import look
from .look import (
    ARROW_F,
    ARROW_V,
    CONTACT_COLOR,
    DISC_F,
    DISC_V,
    GIZMO_PX,
    LEADER_COLOR,
    OBSTACLE_COLOR,
    RING_F,
    RING_V,
    WARN_COLOR,
    Z_BODY,
    Z_CONTACT,
    Z_DISC,
    Z_OBSTACLE,
    Z_SLOT,
    Z_SLOT_GIZMO,
    Z_START_GIZMO,
    yaw_wxyz,
)

# (which gizmo: 'slot', 'start' or 'obstacle', robot or obstacle (None: the leader's start), phase, xy m,
# perf_counter time)
DragCallback = Callable[[str, "int | None", str, tuple[float, float], float], None]
ClickCallback = Callable[["int | None"], None]      # a robot's body clicked (None: the leader)
LABEL_SCALE = 1.25


@dataclass
class RobotNodes:
    """One follower's handles: its body frame (body, warning ring, label), slot and start gizmos."""
    frame: viser.FrameHandle
    body: viser.MeshHandle
    warn: viser.MeshHandle
    label: viser.LabelHandle
    slot: viser.TransformControlsHandle
    slot_ghost: viser.MeshHandle
    start: viser.TransformControlsHandle
    start_ghost: viser.MeshHandle


@dataclass
class ObstacleNodes:
    """One obstacle's handles: the gizmo that drags it and its disc (a child: it moves on the client)."""
    gizmo: viser.TransformControlsHandle
    disc: viser.MeshHandle
    label: viser.LabelHandle


def _gizmo(sc: viser.SceneApi, name: str, xy, z: float, visible: bool = True) -> viser.TransformControlsHandle:
    return sc.add_transform_controls(name, scale=GIZMO_PX, fixed=True, active_axes=(True, True, False),
                                     disable_rotations=True, disable_axes=True, depth_test=False, line_width=3.0,
                                     visible=visible, position=(float(xy[0]), float(xy[1]), z))


class SceneView:
    """The scene handles of one client and the drawing the session's worker asks for."""

    def __init__(self, scene: viser.SceneApi, on_drag: DragCallback, on_click: ClickCallback):
        self.sc = sc = scene
        self._on_drag = on_drag
        self._on_click = on_click
        self.emphasis = 1.0          # presentation mode: bodies, arrows, lines and labels larger
        sc.set_up_direction("+z")
        sc.configure_environment_map(None)
        sc.add_light_ambient("/light/ambient", intensity=1.4)
        sc.add_light_directional("/light/sun", intensity=1.6, position=(0.0, 0.0, 10.0))
        self.grid = sc.add_grid("/ground", width=60.0, height=60.0, cell_size=0.5, section_size=1.0,
                                cell_color=(215, 215, 215), section_color=(150, 150, 150),
                                section_thickness=1.5, shadow_opacity=0.0)
        empty = np.zeros((1, 2, 3), np.float32)
        self.prediction = sc.add_line_segments("/prediction", empty, (0, 0, 0), thickness=2.5,
                                               thickness_units="screen", visible=False)
        self.trails = sc.add_line_segments("/trails", empty, (0, 0, 0), thickness=3.5, thickness_units="screen",
                                           visible=False)
        self.ghost = sc.add_line_segments("/ghost", empty, (150, 150, 150), thickness=2.0, thickness_units="screen",
                                          visible=False)
        self.edges: viser.ArrowsHandle | None = None
        self._edge_size = 0.0
        self.slot_root = sc.add_frame("/slots", show_axes=False, position=(0, 0, 0))
        self.leader_frame = sc.add_frame("/leader", show_axes=False)
        self.leader_body = sc.add_mesh_simple("/leader/body", ARROW_V, ARROW_F, color=LEADER_COLOR,
                                              flat_shading=True, side="double", position=(0, 0, Z_BODY))
        self.leader_label = sc.add_label("/leader/label", "L", anchor="bottom-center",
                                         font_screen_scale=LABEL_SCALE, position=(0, 0.3, 0.05))
        self._clickable(self.leader_body, None)
        self.scale_bar = sc.add_line_segments("/leader/scale", np.zeros((1, 2, 3), np.float32), (30, 30, 30),
                                              thickness=4.0, thickness_units="screen")
        self.scale_label = sc.add_label("/leader/scale/label", "", anchor="top-center",
                                        font_screen_scale=LABEL_SCALE, position=(0, 0, 0.05))
        self.robots: list[RobotNodes] = []
        self.discs: viser.BatchedMeshHandle | None = None      # the bodies' true extent, followers then leader
        self.obstacles: list[ObstacleNodes] = []
        self.contacts = sc.add_point_cloud("/contacts", np.zeros((1, 3), np.float32), CONTACT_COLOR,
                                           point_size=0.04, point_shape="circle", precision="float32", visible=False)
        self.leader_start: viser.TransformControlsHandle | None = None
        self.leader_start_ghost: viser.MeshHandle | None = None
        self.size = 0.0
        self._has_prediction = False

    # ------------------------------------------------------------------ building

    def _bind(self, tc: viser.TransformControlsHandle, which: str, robot: int | None) -> None:
        async def on_update(ev: viser.TransformControlsEvent) -> None:
            if ev.client is not None:
                self._on_drag(which, robot, ev.phase, (float(ev.target.position[0]), float(ev.target.position[1])),
                              time.perf_counter())
        tc.on_update(on_update)

    def _clickable(self, body: viser.MeshHandle, robot: int | None) -> None:
        async def on_click(ev: Any) -> None:
            if ev.client is not None:
                self._on_click(robot)
        body.on_click(on_click)

    def set_emphasis(self, factor: float) -> None:
        """Bodies, arrows and lines factor times thicker, labels larger (applied by the next show_design)."""
        self.emphasis = factor
        self.trails.thickness = 3.5 * factor
        self.prediction.thickness = 2.5 * factor
        for lab in [self.leader_label, self.scale_label, *(r.label for r in self.robots)]:
            lab.font_screen_scale = LABEL_SCALE * (1 + (factor - 1) * 1.5)

    def rebuild(self, p: Preset) -> None:
        """(Re)create every per-follower node (after the robot count changed or a preset was loaded)."""
        for r in self.robots:        # removing a parent removes its children
            for h in (r.frame, r.slot, r.start):
                h.remove()
        if self.leader_start is not None:
            self.leader_start.remove()
        sc = self.sc
        s = self.size = look.body_size(p) * self.emphasis
        label_scale = LABEL_SCALE * (1 + (self.emphasis - 1) * 1.5)
        self.robots = []
        for i, f in enumerate(p.followers):
            c = look.color(i)
            name = f"R{i + 1}"
            frame = sc.add_frame(f"/robots/{name}", show_axes=False, position=(f.pose[0], f.pose[1], 0.0))
            body = sc.add_mesh_simple(f"/robots/{name}/body", ARROW_V, ARROW_F, color=c, flat_shading=True,
                                      side="double", scale=s, position=(0, 0, Z_BODY), wxyz=yaw_wxyz(f.pose[2]))
            warn = sc.add_mesh_simple(f"/robots/{name}/warn", RING_V, RING_F, color=WARN_COLOR, side="double",
                                      scale=1.7 * s, position=(0, 0, Z_SLOT + 0.001), visible=False)
            label = sc.add_label(f"/robots/{name}/label", name, anchor="bottom-center", font_screen_scale=label_scale,
                                 position=(0, 0.55 * s, 0.05))
            self._clickable(body, i)
            slot = _gizmo(sc, f"/slots/{name}", f.offset, Z_SLOT_GIZMO)
            ghost = sc.add_mesh_simple(f"/slots/{name}/ghost", RING_V, RING_F, color=c, side="double", opacity=0.75,
                                       scale=1.3 * s, position=(0, 0, Z_SLOT - Z_SLOT_GIZMO))
            start = _gizmo(sc, f"/start/{name}", f.pose, Z_START_GIZMO, visible=False)
            sghost = sc.add_mesh_simple(f"/start/{name}/ghost", ARROW_V, ARROW_F, color=c, side="double",
                                        opacity=0.35, scale=s, wxyz=yaw_wxyz(f.pose[2]),
                                        position=(0, 0, Z_BODY - Z_START_GIZMO))
            self._bind(slot, "slot", i)
            self._bind(start, "start", i)
            self.robots.append(RobotNodes(frame, body, warn, label, slot, ghost, start, sghost))
        Lp = p.leader.pose
        self.leader_start = _gizmo(sc, "/start/L", Lp, Z_START_GIZMO, visible=False)
        self.leader_start_ghost = sc.add_mesh_simple("/start/L/ghost", ARROW_V, ARROW_F, color=LEADER_COLOR,
                                                     side="double", opacity=0.35, scale=s, wxyz=yaw_wxyz(Lp[2]),
                                                     position=(0, 0, Z_BODY - Z_START_GIZMO))
        self._bind(self.leader_start, "start", None)
        self.leader_body.scale = 1.15 * s
        self.leader_label.position = (0, 0.6 * s, 0.05)
        if self.discs is not None:
            self.discs.remove()
        M1 = len(p.followers) + 1
        xy = np.array([f.pose[:2] for f in p.followers] + [Lp[:2]], np.float32)
        self.discs = sc.add_batched_meshes_simple(
            "/discs", DISC_V, DISC_F, batched_wxyzs=np.tile(np.array([1.0, 0, 0, 0], np.float32), (M1, 1)),
            batched_positions=np.c_[xy, np.full(M1, Z_DISC, np.float32)],
            batched_scales=np.full(M1, p.safety.radius if p.safety else 0.05, np.float32),
            batched_colors=look.robot_colors(M1 - 1), opacity=0.3, side="double", cast_shadow=False,
            receive_shadow=False, visible=p.safety is not None)

    # ------------------------------------------------------------------ the design

    def show_design(self, p: Preset, drag_mode: str, playing: bool, held: set[tuple[str, int | None]]) -> None:
        """Slots, start gizmos and body sizes from the design; gizmos the mouse holds are left alone."""
        s = look.body_size(p) * self.emphasis
        resized = abs(s - self.size) > 1e-9
        show_starts = drag_mode == "Start poses" and not playing
        for i, (f, r) in enumerate(zip(p.followers, self.robots, strict=True)):
            if ("slot", i) not in held:
                r.slot.position = (f.offset[0], f.offset[1], Z_SLOT_GIZMO)
            if ("start", i) not in held:
                r.start.position = (f.pose[0], f.pose[1], Z_START_GIZMO)
            r.start_ghost.wxyz = yaw_wxyz(f.pose[2])
            r.slot.visible = drag_mode == "Slots"
            r.start.visible = show_starts
            if resized:
                r.body.scale = s
                r.warn.scale = 1.7 * s
                r.label.position = (0, 0.55 * s, 0.05)
                r.slot_ghost.scale = 1.3 * s
                r.start_ghost.scale = s
        Lp = p.leader.pose
        assert self.leader_start is not None and self.leader_start_ghost is not None
        if ("start", None) not in held:
            self.leader_start.position = (Lp[0], Lp[1], Z_START_GIZMO)
        self.leader_start_ghost.wxyz = yaw_wxyz(Lp[2])
        self.leader_start.visible = show_starts
        if resized:
            self.leader_start_ghost.scale = s
            self.leader_body.scale = 1.15 * s
            self.leader_label.position = (0, 0.6 * s, 0.05)
            self.size = s
        self.show_safety(p, drag_mode == "Obstacles", held)

    def show_safety(self, p: Preset, dragging: bool, held: set[tuple[str, int | None]]) -> None:
        """The bodies' discs at their true radius and the obstacles (gizmos shown when dragging them)."""
        spec = p.safety
        if self.discs is not None:
            if spec is None:
                if self.discs.visible:
                    self.discs.visible = False
            else:
                r = np.full(len(p.followers) + 1, spec.radius, np.float32)
                if self.discs.batched_scales is None or not np.array_equal(self.discs.batched_scales, r):
                    self.discs.batched_scales = r
                self.discs.visible = True
        obs = [] if spec is None else spec.obstacles
        if len(obs) != len(self.obstacles):
            for o in self.obstacles:
                o.gizmo.remove()
            self.obstacles = []
            for k, ob in enumerate(obs):
                g = _gizmo(self.sc, f"/obstacles/O{k + 1}", ob.center, Z_SLOT_GIZMO, visible=dragging)
                disc = self.sc.add_mesh_simple(f"/obstacles/O{k + 1}/disc", DISC_V, DISC_F, color=OBSTACLE_COLOR,
                                               side="double", opacity=0.85, scale=ob.radius,
                                               position=(0, 0, Z_OBSTACLE - Z_SLOT_GIZMO))
                label = self.sc.add_label(f"/obstacles/O{k + 1}/label", f"O{k + 1}", anchor="center-center",
                                          font_screen_scale=LABEL_SCALE * 0.8, position=(0, 0, 0.05 - Z_SLOT_GIZMO))
                self._bind(g, "obstacle", k)
                self.obstacles.append(ObstacleNodes(g, disc, label))
        for k, (ob, nodes) in enumerate(zip(obs, self.obstacles, strict=True)):
            if ("obstacle", k) not in held:
                nodes.gizmo.position = (ob.center[0], ob.center[1], Z_SLOT_GIZMO)
            nodes.disc.scale = ob.radius
            nodes.gizmo.visible = dragging

    def show_contacts(self, points: np.ndarray | None) -> None:
        """Red marks where contacts began, (n, 2) m (None or empty: none)."""
        if points is None or not len(points):
            if self.contacts.visible:
                self.contacts.visible = False
            return
        self.contacts.points = np.c_[points, np.full(len(points), Z_CONTACT)].astype(np.float32)
        self.contacts.point_size = float(max(0.6 * self.size, 0.03))
        self.contacts.visible = True

    def mark_unreachable(self, unreachable: set[int]) -> None:
        """Red rings and '(!)' on the followers (1-based numbers) the leader cannot reach."""
        for i, r in enumerate(self.robots):
            bad = (i + 1) in unreachable
            if r.warn.visible != bad:
                r.warn.visible = bad
            text = f"R{i + 1} (!)" if bad else f"R{i + 1}"
            if r.label.text != text:
                r.label.text = text

    # ------------------------------------------------------------------ the run

    def show_state(self, poses: np.ndarray, leader: np.ndarray, move_slots: bool) -> None:
        """Bodies at poses (M, 3) and the leader (3,); /slots follows the leader unless move_slots is off."""
        self.leader_frame.position = (float(leader[0]), float(leader[1]), 0.0)
        self.leader_body.wxyz = yaw_wxyz(float(leader[2]))
        if move_slots:
            self.slot_root.position = (float(leader[0]), float(leader[1]), 0.0)
        for r, (x, y, th) in zip(self.robots, poses.tolist(), strict=True):
            r.frame.position = (x, y, 0.0)
            r.body.wxyz = yaw_wxyz(th)
        if self.discs is not None and self.discs.visible:
            xy = np.vstack([poses[:, :2], np.asarray(leader[:2])[None]]).astype(np.float32)
            self.discs.batched_positions = np.c_[xy, np.full(len(xy), Z_DISC, np.float32)]

    def show_edges(self, A: np.ndarray, B: np.ndarray, poses: np.ndarray, leader: np.ndarray, visible: bool) -> None:
        """Arrows j -> i for A and L -> i for B at the robots' positions now."""
        s = self.size
        if not visible or not (A > 0).any() and not (B > 0).any():
            if self.edges is not None:
                self.edges.visible = False
            return
        pts, cols = look.edge_arrows(A, B, poses[:, :2], np.asarray(leader[:2], float), s)
        if self.edges is None:
            self.edges = self.sc.add_arrows("/edges", pts, cols, shaft_radius=0.045 * s, head_radius=0.13 * s,
                                            head_length=0.3 * s)
        else:
            if self._edge_size != s:
                self.edges.shaft_radius = 0.045 * s
                self.edges.head_radius = 0.13 * s
                self.edges.head_length = 0.3 * s
            self.edges.points = pts
            self.edges.colors = cols
        self._edge_size = s
        self.edges.visible = True

    def show_trails(self, paths: list[np.ndarray] | None) -> None:
        """Trails (M + 1 arrays (n, 2) m, the leader last), or hide them (None)."""
        if paths is None:
            self.trails.visible = False
            return
        cols = [look.color(i) for i in range(len(paths) - 1)] + [LEADER_COLOR]
        seg, cs, ok = look.segments(paths, cols, look.Z_TRAIL)
        self.trails.points = seg
        self.trails.colors = cs
        self.trails.visible = ok

    def show_prediction(self, paths: list[np.ndarray] | None, visible: bool) -> None:
        """The predicted run (M + 1 paths (n, 2) m, the leader last) as thin light lines."""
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
        seg, cs, ok = look.segments(paths, [(150, 150, 150)] * len(paths), look.Z_PRED)
        self.ghost.points = seg
        self.ghost.colors = cs
        self.ghost.visible = ok

    def show_scale(self, length: float, below: float) -> None:
        """A scale bar length m long, below m under the leader (it travels with the formation)."""
        z = look.Z_EDGE
        self.scale_bar.points = np.array([[[-length / 2, -below, z], [length / 2, -below, z]]], np.float32)
        self.scale_label.position = (0.0, -below - 0.02, 0.05)
        text = f"{length:g} m"
        if self.scale_label.text != text:
            self.scale_label.text = text

    def show_grid(self, center: tuple[float, float], width: float, cell: float, section: float) -> None:
        """The ground grid centred at center (m), width m, cells and sections m."""
        g = self.grid
        g.position = (center[0], center[1], 0.0)
        g.width = width
        g.height = width
        g.cell_size = cell
        g.section_size = section
