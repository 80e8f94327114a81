"""The 3D scene of one tab: built once per robot count, then only the handles' properties change.

Top-down: grid in metres; under /slots (a frame that sits at the leader) the oriented bodies R1..RM and
the leader as one batched mesh, the slot gizmos, the edge arrows j -> i and the scale bar; the names in world
coordinates (app.gui.labels); start-pose gizmos; the trails (app.gui.trails), the predicted run as line
segments; with a safety section the bodies' true extent as discs (one batched mesh), the obstacles and the
contacts with their times (app.gui.marks).

What a frame sends is kept small (issue 11): the robots are drawn relative to the leader, so a formation
that holds its shape moves with one message for /slots and one for the headings (and the names, which must
be placed in the world); positions and arrows are sent only when they moved by more than MOVE_TOL body sizes.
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
from .labels import LABEL_TOL, Names, declutter
from .look import (
    ARROW_F,
    ARROW_V,
    DISC_F,
    DISC_V,
    LEADER_COLOR,
    RING_F,
    RING_V,
    WARN_COLOR,
    Z_BODY,
    Z_DISC,
    Z_SLOT,
    Z_SLOT_GIZMO,
    yaw_wxyz,
)
from .marks import ContactMarks, ObstacleNodes, Obstacles, SlackRings, gizmo
from .run_paths import RunPaths
from .scale_bar import ScaleBar
from .trails import Trails

__all__ = ["LABEL_TOL", "MOVE_TOL", "DragCallback", "ClickCallback", "SceneView"]

# (which gizmo: 'slot', 'start' or 'obstacle', robot or obstacle (None: the leader's start), phase, xy m,
# perf_counter time)
DragCallback = Callable[[str, "int | None", str, tuple[float, float], float], None]
ClickCallback = Callable[["int | None"], None]      # a robot's body clicked (None: the leader)
MOVE_TOL = 0.02          # body sizes a robot or arrow moves before it is sent again (about a pixel)
YAW_TOL = 0.005          # rad a heading turns before it is sent again


@dataclass
class RobotNodes:
    """One follower's handles (its body is an instance of SceneView.bodies): its name (SceneView.names), slot
    and start gizmos."""
    label: viser.LabelHandle
    slot: viser.TransformControlsHandle
    slot_ghost: viser.MeshHandle
    start: viser.TransformControlsHandle
    start_ghost: viser.MeshHandle


class SceneView:
    """The scene handles of one client and the drawing the session's worker asks for."""

    def __init__(self, scene: viser.SceneApi, on_drag: DragCallback, on_click: ClickCallback,
                 allowed: Callable[[Any], bool] = lambda client: True):
        """allowed(client): whether that tab's drags and clicks count (a lecture: only the lecturer's)."""
        self.sc = sc = scene
        self._on_drag = on_drag
        self._on_click = on_click
        self._allowed = allowed
        self.emphasis = 1.0          # presentation mode: bodies, arrows, lines and labels larger
        sc.set_up_direction("+z")
        sc.configure_environment_map(None)
        sc.add_light_ambient("/light/ambient", intensity=1.4)
        sc.add_light_directional("/light/sun", intensity=1.6, position=(0.0, 0.0, 10.0))
        self.grid = sc.add_grid("/ground", width=60.0, height=60.0, cell_size=0.5, section_size=1.0,
                                cell_color=(215, 215, 215), section_color=(150, 150, 150),
                                section_thickness=1.5, shadow_opacity=0.0)
        self.paths = RunPaths(sc)               # the predicted run and the ghost
        self.prediction, self.ghost = self.paths.prediction, self.paths.ghost
        self.show_prediction, self.show_ghost = self.paths.show_prediction, self.paths.show_ghost
        self.trails = Trails(sc)
        self.edges: viser.ArrowsHandle | None = None
        self._edge_size = 0.0
        self.slot_root = sc.add_frame("/slots", show_axes=False, position=(0, 0, 0))
        self._root = np.zeros(2)                 # where /slots was last put (m): robots are drawn relative to it
        self.bodies: viser.BatchedMeshHandle | None = None     # followers then the leader
        self.warn: viser.BatchedMeshHandle | None = None       # red rings on the followers the leader cannot reach
        self._sent_xy = np.zeros((0, 2))        # positions relative to /slots last sent (M + 1, 2) m
        self._sent_yaw = np.zeros(0)
        self.names = Names(sc)
        self.leader_label, self.scale_label = self.names.leader, self.names.scale
        self.scale = ScaleBar(sc, self.names)
        self.scale_bar = self.scale.handle
        self.robots: list[RobotNodes] = []
        self.discs: viser.BatchedMeshHandle | None = None      # the bodies' true extent, followers then leader
        self.marks = Obstacles(sc, lambda g, k: self._bind(g, "obstacle", k))
        self.contact_marks = ContactMarks(sc)
        self.slack = SlackRings(sc)             # followers whose safety cluster needed slack at the step shown
        self.leader_start: viser.TransformControlsHandle | None = None
        self.leader_start_ghost: viser.MeshHandle | None = None
        self.size = 0.0
        self.m_px: float | None = None          # metres per pixel on the ground in the camera's view (None: unknown)

    # ------------------------------------------------------------------ building

    def _bind(self, tc: viser.TransformControlsHandle, which: str, robot: int | None) -> None:
        async def on_update(ev: viser.TransformControlsEvent) -> None:
            if ev.client is not None and self._allowed(ev.client):
                self._on_drag(which, robot, ev.phase, (float(ev.target.position[0]), float(ev.target.position[1])),
                              time.perf_counter())
        tc.on_update(on_update)

    def _clickable(self, bodies: viser.BatchedMeshHandle, M: int) -> None:
        async def on_click(ev: Any) -> None:
            i = ev.instance_index
            if ev.client is not None and i is not None and self._allowed(ev.client):
                self._on_click(None if i >= M else int(i))
        bodies.on_click(on_click)

    def set_emphasis(self, factor: float) -> None:
        """Bodies, arrows and lines factor times thicker, labels larger (applied by the next show_design)."""
        self.emphasis = factor
        self.trails.set_emphasis(factor)
        self.paths.set_emphasis(factor)
        self.names.set_emphasis(factor)

    def rebuild(self, p: Preset) -> None:
        """(Re)create every per-follower node (after the robot count changed or a preset was loaded)."""
        for r in self.robots:        # removing a parent removes its children
            for h in (r.slot, r.start):
                h.remove()
        for old in (self.leader_start, self.bodies, self.warn, self.discs):
            if old is not None:
                old.remove()
        self.trails.clear()
        sc = self.sc
        s = self.size = look.body_size(p) * self.emphasis
        gz = look.start_gizmo_z(s)
        M = len(p.followers)
        self.names.rebuild(M, self.emphasis)
        self.robots = []
        for i, f in enumerate(p.followers):
            c = look.color(i)
            name = f"R{i + 1}"
            label = self.names.robots[i]
            slot = gizmo(sc, f"/slots/{name}", f.offset, Z_SLOT_GIZMO)
            ghost = sc.add_mesh_simple(f"/slots/{name}/ghost", RING_V, RING_F, color=c, side="double", opacity=0.75,
                                       scale=1.3 * s, position=(0, 0, Z_SLOT - Z_SLOT_GIZMO))
            start = gizmo(sc, f"/start/{name}", f.pose, gz, visible=False)
            sghost = sc.add_mesh_simple(f"/start/{name}/ghost", ARROW_V, ARROW_F, color=c, side="double",
                                        opacity=0.35, scale=s, wxyz=yaw_wxyz(f.pose[2]),
                                        position=(0, 0, Z_BODY - gz))
            self._bind(slot, "slot", i)
            self._bind(start, "start", i)
            self.robots.append(RobotNodes(label, slot, ghost, start, sghost))
        Lp = p.leader.pose
        self.leader_start = gizmo(sc, "/start/L", Lp, gz, visible=False)
        self.leader_start_ghost = sc.add_mesh_simple("/start/L/ghost", ARROW_V, ARROW_F, color=LEADER_COLOR,
                                                     side="double", opacity=0.35, scale=s, wxyz=yaw_wxyz(Lp[2]),
                                                     position=(0, 0, Z_BODY - gz))
        self._bind(self.leader_start, "start", None)
        xy = np.array([f.pose[:2] for f in p.followers] + [Lp[:2]], float)
        yaw = np.array([f.pose[2] for f in p.followers] + [Lp[2]], float)
        rel = xy - self._root
        one = np.tile(np.array([1.0, 0, 0, 0], np.float32), (M + 1, 1))
        self.bodies = sc.add_batched_meshes_simple(
            "/slots/bodies", ARROW_V, ARROW_F, batched_wxyzs=look.yaw_wxyzs(yaw),
            batched_positions=np.c_[rel, np.full(M + 1, Z_BODY)].astype(np.float32),
            batched_scales=self._body_scales(M, s), batched_colors=look.linear(look.robot_colors(M)), flat_shading=True,
            side="double")
        self._clickable(self.bodies, M)
        self.warn = sc.add_batched_meshes_simple(
            "/slots/warn", RING_V, RING_F, batched_wxyzs=one[:M],
            batched_positions=np.c_[rel[:M], np.full(M, Z_SLOT + 0.001)].astype(np.float32),
            batched_scales=np.zeros(M, np.float32), batched_colors=look.linear(np.tile(WARN_COLOR, (M, 1))),
            side="double", cast_shadow=False,
            receive_shadow=False, visible=False)
        self.discs = sc.add_batched_meshes_simple(
            "/slots/discs", DISC_V, DISC_F, batched_wxyzs=one,
            batched_positions=np.c_[rel, np.full(M + 1, Z_DISC)].astype(np.float32),
            batched_scales=np.full(M + 1, p.safety.radius if p.safety else 0.05, np.float32),
            batched_colors=look.linear(look.disc_colors(M)), side="double", cast_shadow=False,
            receive_shadow=False, visible=p.safety is not None, position=(0.0, 0.0, look.disc_lift(s)))
        self.slack.rebuild(rel[:M], s)
        self._sent_xy, self._sent_yaw = rel, yaw
        self.names.set_layout(np.array([f.offset for f in p.followers], float), s)
        self.names.place(xy, exact=True)

    @staticmethod
    def _body_scales(M: int, s: float) -> np.ndarray:
        return np.r_[np.full(M, s), 1.15 * s].astype(np.float32)

    # ------------------------------------------------------------------ the design

    def show_design(self, p: Preset, drag_mode: str, playing: bool, held: set[tuple[str, int | None]]) -> None:
        """Slots, start gizmos and body sizes from the design; gizmos the mouse holds are left alone."""
        s = look.body_size(p) * self.emphasis
        resized = abs(s - self.size) > 1e-9
        gz = look.start_gizmo_z(s)
        show_starts = drag_mode == "Start poses" and not playing
        for i, (f, r) in enumerate(zip(p.followers, self.robots, strict=True)):
            if ("slot", i) not in held:
                r.slot.position = (f.offset[0], f.offset[1], Z_SLOT_GIZMO)
            if ("start", i) not in held:
                r.start.position = (f.pose[0], f.pose[1], gz)
            r.start_ghost.wxyz = yaw_wxyz(f.pose[2])
            r.slot.visible = drag_mode == "Slots"
            r.start.visible = show_starts
            if resized:
                r.slot_ghost.scale = 1.3 * s
                r.start_ghost.scale = s
                r.start_ghost.position = (0, 0, Z_BODY - gz)
        Lp = p.leader.pose
        assert self.leader_start is not None and self.leader_start_ghost is not None
        if ("start", None) not in held:
            self.leader_start.position = (Lp[0], Lp[1], gz)
        self.leader_start_ghost.wxyz = yaw_wxyz(Lp[2])
        self.leader_start.visible = show_starts
        if resized and self.bodies is not None and self.warn is not None:
            M = len(self.robots)
            self.leader_start_ghost.scale = s
            self.leader_start_ghost.position = (0, 0, Z_BODY - gz)
            self.size = s
            self.bodies.batched_scales = self._body_scales(M, s)
            if self.discs is not None:
                self.discs.position = (0.0, 0.0, look.disc_lift(s))
            warned = self.warn.batched_scales is not None and np.asarray(self.warn.batched_scales) > 0
            self.warn.batched_scales = np.where(warned, 1.7 * s, 0.0).astype(np.float32)
        self.names.set_layout(np.array([f.offset for f in p.followers], float), self.size)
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
                if not self.discs.visible and len(self._sent_xy) == len(r):
                    self.discs.batched_positions = np.c_[self._sent_xy, np.full(len(r), Z_DISC)].astype(np.float32)
                    self.discs.visible = True
        self.marks.show([] if spec is None else spec.obstacles, dragging, held)

    @property
    def obstacles(self) -> list[ObstacleNodes]:
        """The obstacles' nodes (gizmo, disc, label), in the preset's order."""
        return self.marks.nodes

    @property
    def contacts(self) -> viser.PointCloudHandle:
        """The contacts' red dots."""
        return self.contact_marks.dots

    def show_contacts(self, points: np.ndarray | None, times: np.ndarray | None = None) -> None:
        """Red marks where contacts began, (n, 2) m, with their times (n,) s beside them (None or empty: none)."""
        self.contact_marks.show(points, times, self.size)

    def mark_unreachable(self, unreachable: set[int]) -> None:
        """Red rings and '(!)' on the followers (1-based numbers) the leader cannot reach."""
        bad = np.array([(i + 1) in unreachable for i in range(len(self.robots))], bool)
        if self.warn is not None:
            scales = np.where(bad, 1.7 * self.size, 0.0).astype(np.float32)
            if self.warn.batched_scales is None or not np.array_equal(self.warn.batched_scales, scales):
                self.warn.batched_scales = scales
            if bad.any() and not self.warn.visible and len(self._sent_xy) == len(bad) + 1:
                # show_state moves the rings only while they are shown: put them under the bodies first
                # (they were left where the robots were when last shown, off the screen: no ring was seen)
                self.warn.batched_positions = np.c_[self._sent_xy[:-1], np.full(len(bad), Z_SLOT + 0.001)].astype(
                    np.float32)
            if self.warn.visible != bool(bad.any()):
                self.warn.visible = bool(bad.any())
        self.names.mark(bad)

    def show_slack(self, mask: np.ndarray) -> None:
        """Outline the followers mask (M,) bool whose safety cluster needed slack at the step shown."""
        if len(self._sent_xy) == len(mask) + 1:
            self.slack.show(mask, self._sent_xy[:-1], self.size)

    # ------------------------------------------------------------------ the run

    def show_state(self, poses: np.ndarray, leader: np.ndarray, move_slots: bool, exact: bool = False) -> None:
        """Bodies at poses (M, 3) and the leader (3,); /slots follows the leader unless move_slots is off.
        Only what moved more than MOVE_TOL body sizes (or YAW_TOL) is sent, everything with exact=True."""
        if self.bodies is None or self.warn is None or self.discs is None:
            return
        if move_slots:
            self._root = np.asarray(leader[:2], float).copy()
            self.slot_root.position = (float(leader[0]), float(leader[1]), 0.0)
        xy = np.vstack([poses[:, :2], np.asarray(leader[:2])[None]]) - self._root
        yaw = np.r_[poses[:, 2], leader[2]]
        tol = 0.0 if exact else MOVE_TOL * self.size
        if len(xy) != len(self._sent_xy) or exact or float(np.abs(xy - self._sent_xy).max(initial=0.0)) > tol:
            z = np.c_[xy, np.full(len(xy), Z_BODY)].astype(np.float32)
            self.bodies.batched_positions = z
            if self.warn.visible:
                self.warn.batched_positions = np.c_[xy[:-1], np.full(len(xy) - 1, Z_SLOT + 0.001)].astype(np.float32)
            if self.discs.visible:
                z[:, 2] = Z_DISC
                self.discs.batched_positions = z
            self.slack.follow(xy[:-1])
            self._sent_xy = xy
        turned = np.abs(np.remainder(yaw - self._sent_yaw + np.pi, 2 * np.pi) - np.pi) if len(yaw) == len(
            self._sent_yaw) else None
        if turned is None or exact or float(np.nanmax(turned, initial=0.0)) > YAW_TOL or np.isnan(turned).any():
            self.bodies.batched_wxyzs = look.yaw_wxyzs(yaw)
            self._sent_yaw = yaw
        self.names.place(xy + self._root, exact)

    def declutter(self, extra: list[viser.LabelHandle]) -> None:
        """No label over another (issue 23, item 11: in the Whole-run view the names, L and the change times piled
        up): the names first (L, R1..RM), the scale's length, the contacts' times, the obstacles' names, then
        extra (the timeline's change times); one that would overlap a label before it is hidden meanwhile."""
        cm = self.contact_marks
        declutter([self.names.leader, *self.names.robots, self.names.scale, *cm.times[:cm.shown],
                   *(o.label for o in self.obstacles), *extra], self.m_px)

    def drawn_xy(self) -> np.ndarray:
        """Where the bodies are drawn now, followers then the leader: (M + 1, 2) m in the world."""
        if self.bodies is None or self.bodies.batched_positions is None:
            return np.zeros((0, 2))
        rel = np.asarray(self.bodies.batched_positions, float).reshape(-1, 3)[:, :2]
        return rel + np.asarray(self.slot_root.position, float)[:2]

    def show_edges(self, A: np.ndarray, B: np.ndarray, poses: np.ndarray, leader: np.ndarray, visible: bool) -> None:
        """Arrows j -> i for A and L -> i for B at the robots' positions now (relative to /slots)."""
        s = self.size
        if not visible or not (A > 0).any() and not (B > 0).any():
            if self.edges is not None and self.edges.visible:
                self.edges.visible = False
            return
        pts, cols = look.edge_arrows(A, B, poses[:, :2] - self._root, np.asarray(leader[:2], float) - self._root, s)
        if self.edges is None:
            self.edges = self.sc.add_arrows("/slots/edges", pts, cols, shaft_radius=0.045 * s, head_radius=0.13 * s,
                                            head_length=0.3 * s)
        else:
            if self._edge_size != s:
                self.edges.shaft_radius = 0.045 * s
                self.edges.head_radius = 0.13 * s
                self.edges.head_length = 0.3 * s
            old = np.asarray(self.edges.points)
            if old.shape != pts.shape or float(np.abs(old - pts).max(initial=0.0)) > MOVE_TOL * s:
                self.edges.points = pts
            if not np.array_equal(np.asarray(self.edges.colors), cols):
                self.edges.colors = cols
        self._edge_size = s
        if not self.edges.visible:
            self.edges.visible = True

    def show_scale(self, length: float, below: float, at: tuple[float, float] | None = None,
                   world: tuple[float, float] | None = None) -> None:
        """The scale bar (app.gui.scale_bar): length m long, below m under the leader, at (x, y) m relative to
        the leader, or at (x, y) m in the world (world), where it stays while the formation moves."""
        self.scale.show(length, below, at, world)

    def show_grid(self, center: tuple[float, float], width: float, cell: float, section: float) -> None:
        """The ground grid centred at center (m), width m, cells and sections m."""
        g = self.grid
        g.position = (center[0], center[1], 0.0)
        g.width = width
        g.height = width
        g.cell_size = cell
        g.section_size = section
