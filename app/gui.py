"""Browser GUI of Formation Designer (viser 1.1.1).

Every browser tab is its own ``Session``: its own design (a core Preset), its own Simulation and its
own scene and panel (built per client with client.scene / client.gui). GUI callbacks only post
intents to the session's queue; ONE worker thread per session owns the design, the Simulation and
every view update (scene at ~25 Hz, plots at ~4 Hz). A second thread per session re-simulates the
whole run after each design change (the "predicted run"); stale predictions are cancelled by a
generation counter.

Entry point: ``serve(preset_path=None, host="127.0.0.1", port=8080, open_browser=False, block=True)``.
"""
from __future__ import annotations

import math
import queue
import re
import sys
import threading
import time
import traceback
import warnings
from collections import deque
from pathlib import Path

import numpy as np
import viser
import viser.uplot as uplot
from viser.transforms import SO3

import core
from core import Preset, PresetError, Scenario, Simulation
from core import metrics as cmetrics
from core.analysis import analyze
from core.limits import GUI_MAX_FOLLOWERS

from . import gui_design as gd
from .outputs import trajectory_csv

# A tab closed while its worker was drawing a frame: viser warns about each message still queued for the
# gone client. Expected and harmless (the session stops right after, Designer._on_disconnect).
warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection", category=UserWarning)

# ----------------------------------------------------------------------------- look

PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (188, 189, 34), (23, 190, 207), (0, 90, 160), (200, 100, 0),
           (0, 120, 60), (110, 60, 170)]
LEADER_COLOR = (45, 45, 45)
WARN_COLOR = (220, 20, 30)
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x", "max")

SCENE_HZ = 25.0          # robots, edges, slots
TRAIL_HZ = 10.0
PLOT_HZ = 4.0
STATUS_HZ = 5.0
HISTORY_CAP = 3000       # points kept per plot series
PLOT_POINTS = 600        # points sent per plot update (decimated)
TRAIL_CAP = 1500         # points kept per trail
PRED_POINTS = 800        # points drawn per predicted path
PRED_DRAG_INTERVAL = 0.2  # s between predictions while a slot is dragged
MATRIX_MAX = 10          # up to this many followers the whole adjacency matrix is shown as toggles

Z_PRED, Z_TRAIL, Z_SLOT, Z_EDGE, Z_BODY = 0.001, 0.002, 0.004, 0.012, 0.01
Z_SLOT_GIZMO, Z_START_GIZMO = 0.30, 0.34
GIZMO_PX = 60.0


def color(i: int) -> tuple[int, int, int]:
    return PALETTE[i % len(PALETTE)]


def css(c) -> str:
    return f"rgb({c[0]},{c[1]},{c[2]})"


def lighten(c, f=0.55):
    return tuple(int(round(x + (255 - x) * f)) for x in c)


_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+\-.!|~>])")


def md_escape(text: str) -> str:
    """Plain text shown inside markdown: no HTML, no markdown syntax."""
    text = str(text).replace("&", "&amp;").replace("<", "&lt;")
    lines = [_MD_SPECIAL.sub(r"\\\1", ln) for ln in text.splitlines()]
    return "  \n".join(lines)


def safe_filename(name: str, suffix: str = ".json") -> str:
    stem = re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-")[:60] or "formation"
    return stem + suffix


def yaw_wxyz(theta: float):
    return tuple(SO3.from_z_radians(float(theta)).wxyz)


def _arrow_mesh():
    """A flat arrowhead of unit length pointing +x (heading), 0.15 thick."""
    outline = np.array([[0.6, 0.0], [-0.4, 0.42], [-0.18, 0.0], [-0.4, -0.42]])
    h = 0.15
    v = np.vstack([np.c_[outline, np.zeros(4)], np.c_[outline, np.full(4, h)]]).astype(np.float32)
    faces = [[4, 5, 6], [4, 6, 7], [0, 2, 1], [0, 3, 2]]
    for a in range(4):
        b = (a + 1) % 4
        faces += [[a, b, b + 4], [a, b + 4, a + 4]]
    return v, np.array(faces, dtype=np.uint32)


def _ring_mesh(r_in=0.42, r_out=0.55, n=40):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    v = np.vstack([np.c_[r_in * np.cos(a), r_in * np.sin(a), np.zeros(n)],
                   np.c_[r_out * np.cos(a), r_out * np.sin(a), np.zeros(n)]]).astype(np.float32)
    f = []
    for k in range(n):
        k2 = (k + 1) % n
        f += [[k, n + k, n + k2], [k, n + k2, k2]]
    return v, np.array(f, dtype=np.uint32)


ARROW_V, ARROW_F = _arrow_mesh()
RING_V, RING_F = _ring_mesh()


def body_size(p: Preset) -> float:
    """Body length (m) from the pattern's smallest spacing (slots and the leader)."""
    offs = np.array([f.offset for f in p.followers], float).reshape(-1, 2)
    pts = np.vstack([np.zeros((1, 2)), offs])
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    d = d[np.triu_indices(len(pts), 1)]
    d = d[d > 1e-6]
    dmin = float(d.min()) if len(d) else 0.5
    return float(np.clip(0.55 * dmin, 0.04, 0.6))


def leader_path(p: Preset, n: int = 240) -> np.ndarray:
    x0, y0, th0 = p.leader.pose
    t = np.linspace(0, p.duration, n)
    v, w = p.leader.v, p.leader.omega
    th = th0 + w * t
    if abs(w) < 1e-9:
        return np.c_[x0 + v * t * np.cos(th0), y0 + v * t * np.sin(th0)]
    return np.c_[x0 + v / w * (np.sin(th) - np.sin(th0)), y0 - v / w * (np.cos(th) - np.cos(th0))]


def _decimate(n: int, cap: int) -> np.ndarray:
    if n <= cap:
        return np.arange(n)
    idx = np.linspace(0, n - 1, cap).round().astype(int)
    return np.unique(idx)


def _segments(paths: list[np.ndarray], cols: list[tuple], z: float):
    """Polylines (each (K, 2)) to (S, 2, 3) segments and (S, 2, 3) colours."""
    segs, cs = [], []
    for pth, c in zip(paths, cols):
        if len(pth) < 2:
            continue
        p3 = np.c_[pth, np.full(len(pth), z)]
        s = np.stack([p3[:-1], p3[1:]], axis=1)
        segs.append(s)
        cs.append(np.broadcast_to(np.array(c, np.uint8), s.shape).copy())
    if not segs:
        return np.zeros((1, 2, 3), np.float32), np.zeros((1, 2, 3), np.uint8), False
    return np.concatenate(segs).astype(np.float32), np.concatenate(cs), True


class _Cancelled(Exception):
    pass


# ----------------------------------------------------------------------------- prediction

class Predictor:
    """Re-simulates the whole run in the background; only the newest request is drawn."""

    def __init__(self, session: "Session"):
        self.session = session
        self.cv = threading.Condition()
        self.pending: tuple[int, Scenario] | None = None
        self.gen = 0
        self.closed = False
        self.busy = False
        self.thread = threading.Thread(target=self._run, name=f"predict-{session.client_id}", daemon=True)
        self.thread.start()

    def request(self, scenario: Scenario) -> int:
        with self.cv:
            self.gen += 1
            self.pending = (self.gen, scenario)
            self.cv.notify()
            return self.gen

    def close(self):
        with self.cv:
            self.closed = True
            self.gen += 1
            self.cv.notify()

    def _run(self):
        while True:
            with self.cv:
                while self.pending is None and not self.closed:
                    self.cv.wait()
                if self.closed:
                    return
                gen, sc = self.pending
                self.pending = None
                self.busy = True

            def progress(k, n, gen=gen):
                if self.gen != gen or self.closed:
                    raise _Cancelled()
            try:
                res = core.simulate(sc, progress=progress)
            except _Cancelled:
                continue
            except Exception as e:   # never kill the session
                self.session._log_error("prediction", e)
                continue
            finally:
                self.busy = False
            if self.gen == gen and not self.closed:
                try:
                    self.session._draw_prediction(res, gen)
                except Exception as e:
                    self.session._log_error("drawing the prediction", e)


# ----------------------------------------------------------------------------- session

class Session:
    """One browser tab: design, simulation, worker thread, scene and panel."""

    def __init__(self, designer: "Designer", client: viser.ClientHandle, preset: Preset):
        self.designer = designer
        self.client = client
        self.client_id = client.client_id
        self.preset: Preset = preset
        self.scenario = Scenario.from_preset(preset)
        self.sim = Simulation(self.scenario, history=HISTORY_CAP)   # bounded memory in endless runs
        self.q: "queue.Queue[tuple]" = queue.Queue()
        self.closed = False
        self.playing = False
        self.speed = "1x"
        self.handles_mode = "Slots"
        self.selected = 0          # -1 = leader, else follower index
        self.show = {"trails": True, "prediction": True, "edges": True}
        self.follow = False
        self._follow_ref = None
        self._typed: dict[str, tuple] = {}
        self.errors: list[str] = []       # internal errors (for tests / diagnosis)
        self.notifications: list[tuple[str, str]] = []   # (title, body) sent to the client
        self.message = ""                 # last run message (diverged, finished, ...)
        # state published for readers (tests)
        self.sim_t = 0.0
        self.sim_k = 0
        self.poses = self.sim.poses.copy()
        # prediction bookkeeping
        self.pred_gen_requested = 0
        self.pred_gen_drawn = 0
        self.pred_drawn_at = 0.0
        self.pred_result = None
        self._last_drag_pred = 0.0
        self._drag_end_pending: tuple[int, float] | None = None   # (gen, perf time of 'end' event)
        self.latencies: list[float] = []
        self.drag_events: list[tuple[str, int]] = []
        self.slots_held: set[int] = set()       # slots being dragged: /slots stays put meanwhile
        self._lock = threading.RLock()
        self._reset_history()
        self._err_base = self.cons_err[0]
        self._build_scene()
        self._build_gui()
        self.fit_view()
        self.predictor = Predictor(self)
        self._refresh_all()
        self.worker = threading.Thread(target=self._work, name=f"session-{self.client_id}", daemon=True)
        self.worker.start()
        self._request_prediction()

    # ------------------------------------------------------------------ public (tests, designer)

    def preset_json(self) -> str:
        return self.preset.to_json()

    def post(self, *intent) -> None:
        if not self.closed:
            self.q.put(intent)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.q.put(("stop",))
        self.predictor.close()
        if threading.current_thread() is not self.worker:
            self.worker.join(timeout=5)

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until the worker has handled every intent posted so far (tests)."""
        ev = threading.Event()
        self.post("sync", ev)
        return ev.wait(timeout)

    # ------------------------------------------------------------------ helpers

    def notify(self, title: str, body: str, color: str | None = None, seconds: float | None = 10.0):
        self.notifications.append((title, body))
        try:
            self.client.add_notification(title, body, auto_close_seconds=seconds, color=color,
                                         with_close_button=True)
        except Exception:
            pass

    def _log_error(self, where: str, e: BaseException):
        msg = f"{where}: {type(e).__name__}: {e}"
        self.errors.append(msg)
        print(f"[formation-designer] session {self.client_id}: {msg}", file=sys.stderr)
        traceback.print_exc()
        self.notify("Internal error", f"Something went wrong while {where}. The session keeps running. ({e})",
                    color="red")

    # ------------------------------------------------------------------ scene

    def _build_scene(self):
        sc = self.client.scene
        sc.set_up_direction("+z")
        sc.configure_environment_map(None)
        sc.add_light_ambient("/light/ambient", intensity=1.4)
        sc.add_light_directional("/light/sun", intensity=1.6, position=(0.0, 0.0, 10.0))
        self.grid = sc.add_grid("/ground", width=60.0, height=60.0, cell_size=0.5, section_size=1.0,
                                cell_color=(215, 215, 215), section_color=(150, 150, 150),
                                section_thickness=1.5, shadow_opacity=0.0)
        self.pred_h = sc.add_line_segments("/prediction", np.zeros((1, 2, 3), np.float32), (0, 0, 0),
                                           thickness=2.5, thickness_units="screen", visible=False)
        self.trail_h = sc.add_line_segments("/trails", np.zeros((1, 2, 3), np.float32), (0, 0, 0),
                                            thickness=3.5, thickness_units="screen", visible=False)
        self.edges_h = None
        self.slot_root = sc.add_frame("/slots", show_axes=False, position=(0, 0, 0))
        self.leader_frame = sc.add_frame("/leader", show_axes=False)
        self.leader_body = sc.add_mesh_simple("/leader/body", ARROW_V, ARROW_F, color=LEADER_COLOR,
                                              flat_shading=True, side="double", position=(0, 0, Z_BODY))
        self.leader_label = sc.add_label("/leader/label", "L", anchor="bottom-center",
                                         font_screen_scale=1.25, position=(0, 0.3, 0.05))
        self.start_leader = None
        self.robot_nodes: list[dict] = []
        self.slot_nodes: list[dict] = []
        self.start_nodes: list[dict] = []
        self._build_robot_nodes()

    def _build_robot_nodes(self):
        """(Re)create every per-follower scene node (after the robot count changed)."""
        sc = self.client.scene
        self.slots_held.clear()          # a drag of a removed gizmo never ends
        for group in (self.robot_nodes, self.slot_nodes, self.start_nodes):
            for nd in group:   # removing a parent removes its children
                h = nd.get("frame", nd.get("tc"))
                try:
                    h.remove()
                except Exception:
                    pass
            group.clear()
        if self.start_leader is not None:
            try:
                self.start_leader["tc"].remove()
            except Exception:
                pass
        p = self.preset
        s = body_size(p)
        self.size = s
        for i, f in enumerate(p.followers):
            c = color(i)
            name = f"R{i + 1}"
            fr = sc.add_frame(f"/robots/{name}", show_axes=False, position=(f.pose[0], f.pose[1], 0.0))
            body = sc.add_mesh_simple(f"/robots/{name}/body", ARROW_V, ARROW_F, color=c, flat_shading=True,
                                      side="double", scale=s, position=(0, 0, Z_BODY), wxyz=yaw_wxyz(f.pose[2]))
            warn = sc.add_mesh_simple(f"/robots/{name}/warn", RING_V, RING_F, color=WARN_COLOR, side="double",
                                      scale=1.7 * s, position=(0, 0, Z_SLOT + 0.001), visible=False)
            label = sc.add_label(f"/robots/{name}/label", name, anchor="bottom-center", font_screen_scale=1.25,
                                 position=(0, 0.55 * s, 0.05))
            self.robot_nodes.append({"frame": fr, "body": body, "warn": warn, "label": label})
            # pattern slot: gizmo under /slots (which sits at the leader), ghost ring as its child
            tc = sc.add_transform_controls(f"/slots/{name}", scale=GIZMO_PX, fixed=True,
                                           active_axes=(True, True, False), disable_rotations=True,
                                           disable_axes=True, depth_test=False, line_width=3.0,
                                           position=(f.offset[0], f.offset[1], Z_SLOT_GIZMO))
            ghost = sc.add_mesh_simple(f"/slots/{name}/ghost", RING_V, RING_F, color=c, side="double",
                                       opacity=0.75, scale=1.3 * s, position=(0, 0, Z_SLOT - Z_SLOT_GIZMO))
            self._bind_drag(tc, "slot_drag", i)
            self.slot_nodes.append({"tc": tc, "ghost": ghost})
            st = sc.add_transform_controls(f"/start/{name}", scale=GIZMO_PX, fixed=True,
                                           active_axes=(True, True, False), disable_rotations=True,
                                           disable_axes=True, depth_test=False, line_width=3.0, visible=False,
                                           position=(f.pose[0], f.pose[1], Z_START_GIZMO))
            sghost = sc.add_mesh_simple(f"/start/{name}/ghost", ARROW_V, ARROW_F, color=c, side="double",
                                        opacity=0.35, scale=s, wxyz=yaw_wxyz(f.pose[2]),
                                        position=(0, 0, Z_BODY - Z_START_GIZMO))
            self._bind_drag(st, "start_drag", i)
            self.start_nodes.append({"tc": st, "ghost": sghost})
        L = p.leader.pose
        st = sc.add_transform_controls("/start/L", scale=GIZMO_PX, fixed=True, active_axes=(True, True, False),
                                       disable_rotations=True, disable_axes=True, depth_test=False, line_width=3.0, visible=False,
                                       position=(L[0], L[1], Z_START_GIZMO))
        sghost = sc.add_mesh_simple("/start/L/ghost", ARROW_V, ARROW_F, color=LEADER_COLOR, side="double",
                                    opacity=0.35, scale=s, wxyz=yaw_wxyz(L[2]),
                                    position=(0, 0, Z_BODY - Z_START_GIZMO))
        self._bind_drag(st, "start_drag", None)
        self.start_leader = {"tc": st, "ghost": sghost}
        self.leader_body.scale = s * 1.15
        self.leader_label.position = (0, 0.6 * s, 0.05)
        self._edge_key = None

    def _bind_drag(self, tc, intent: str, i):
        """Post (intent, robot, phase, xy, time) for each drag update of a gizmo: 'slot_drag' or
        'start_drag' (i = None: the leader's start)."""
        async def on_update(ev: viser.TransformControlsEvent, i=i):
            if ev.client is None:
                return
            self.post(intent, i, ev.phase, tuple(ev.target.position[:2]), time.perf_counter())
        tc.on_update(on_update)

    def fit_view(self, kind: str = "run"):
        """Camera straight above: 'run' frames the whole (predicted) run, 'formation' the group now."""
        p = self.preset
        offs = np.array([f.offset for f in p.followers])
        if kind in ("formation", "follow"):
            L = np.asarray(self.sim.leader[:2], float)
            pts = [L[None, :], L + offs]
            if kind == "formation":
                pts.append(np.asarray(self.sim.poses[:, :2], float))
        else:
            pts = [leader_path(p), np.array([f.pose[:2] for f in p.followers]), np.array(p.leader.pose[:2]) + offs]
            if self.pred_result is not None:
                pp = self.pred_result.poses[:, :, :2].reshape(-1, 2)
                pts.append(pp[:: max(1, len(pp) // 4000)])
        P = np.vstack(pts)
        P = P[np.isfinite(P).all(axis=1)]
        ref = np.asarray(pts[0][0], float)
        P = P[np.abs(P - ref).max(axis=1) < 1e3] if len(P) else P
        if not len(P):
            P = ref[None, :]
        lo, hi = P.min(axis=0), P.max(axis=0)
        ext = np.maximum(hi - lo, 1.0 if kind == "run" else max(0.6, 6 * self.size))
        W, H = 1280.0, 800.0
        try:
            if self.client.camera.image_width and self.client.camera.image_height:
                W, H = float(self.client.camera.image_width), float(self.client.camera.image_height)
        except Exception:
            pass
        # the control panel covers about the right third; keep the scene in the left part
        vis_w = max(W - 420.0 * (W / 1280.0 if W > 1600 else 1.0), W * 0.55)
        fov = math.radians(30.0)
        need_h = max(ext[1], ext[0] * H / vis_w) * 1.25
        height = (need_h / 2) / math.tan(fov / 2)
        cx, cy = (lo + hi) / 2
        # shift the look-at so the content centre lands in the middle of the visible part
        world_per_px = need_h / H
        shift = (W - vis_w) / 2 * world_per_px
        look = np.array([cx + shift, cy, 0.0])
        cam = self.client.camera
        try:
            cam.up_direction = (0.0, 0.0, 1.0)
            cam.fov = fov
            cam.position = (look[0], look[1] - 0.01 * height, height)   # (moves look_at along)
            cam.look_at = tuple(look)
        except Exception as e:
            self.errors.append(f"camera: {e}")
        raw = max(ext.max(), 1e-3) / 10
        base = 10 ** math.floor(math.log10(raw))
        cell = min((m * base for m in (1, 2, 5, 10) if m * base >= raw), default=10 * base)
        sec = cell * 2
        self.view_info = {"look_at": look, "height": height, "fov": fov}
        if kind != "run":
            return
        gw = max(ext.max() * 6, 20 * sec)
        self.grid.position = (round(cx / sec) * sec, round(cy / sec) * sec, 0.0)
        self.grid.width = gw
        self.grid.height = gw
        self.grid.cell_size = cell
        self.grid.section_size = sec
        self.view_info = {"look_at": look, "height": height, "fov": fov}

    # ------------------------------------------------------------------ GUI

    def _build_gui(self):
        g = self.client.gui
        g.configure_theme(control_width="large", show_share_button=False, dark_mode=False,
                          brand_color=(30, 100, 190))
        g.set_panel_label("Formation Designer")
        self.title_md = g.add_markdown("")
        self.status_md = g.add_markdown("")
        self.run_bg = g.add_button_group("Run", ("Play", "Pause", "Step", "Reset"))
        self.run_bg.on_click(self._cb(lambda ev: self.post(ev.target.value.lower())))
        self.speed_dd = g.add_dropdown("Speed", SPEEDS, initial_value=self.speed,
                                       hint="Simulated seconds per wall-clock second; 'max' runs as fast as possible")
        self.speed_dd.on_update(self._cb(lambda ev: self.post("speed", ev.target.value)))
        self.tabs = g.add_tab_group()
        self.tab_design = self.tabs.add_tab("Design", viser.Icon.PENCIL)
        self.tab_graph = self.tabs.add_tab("Graph", viser.Icon.TOPOLOGY_STAR)
        self.tab_params = self.tabs.add_tab("Parameters", viser.Icon.ADJUSTMENTS)
        self.tab_analysis = self.tabs.add_tab("Analysis", viser.Icon.REPORT_ANALYTICS)
        self.tab_plots = self.tabs.add_tab("Plots", viser.Icon.CHART_LINE)
        self.tab_presets = self.tabs.add_tab("Presets", viser.Icon.FILE)
        self._build_design_tab()
        self._build_graph_tab()
        self._build_params_tab()
        with self.tab_analysis:
            self.analysis_md = g.add_markdown("")
            self.metrics_md = g.add_markdown("")
            self.pred_md = g.add_markdown("*Predicted run: computing...*")
        self._build_plots()
        self._build_presets_tab()

    def _cb(self, fn):
        """Wrap a GUI callback: only user events (G4), never raise."""
        async def wrapped(ev):
            if ev.client is None:
                return
            try:
                fn(ev)
            except Exception as e:
                self._log_error("handling a GUI event", e)
        return wrapped

    def _build_design_tab(self):
        g = self.client.gui
        with self.tab_design:
            self.handles_bg = g.add_button_group("Drag", ("Slots", "Start poses", "Off"),
                                                 hint="Which handles the mouse drags in the scene")
            self.handles_bg.on_click(self._cb(lambda ev: self.post("handles", ev.target.value)))
            self.handles_md = g.add_markdown("")
            self.sel_dd = g.add_dropdown("Robot", self._robot_options(), initial_value="R1")
            self.sel_dd.on_update(self._cb(lambda ev: self.post("select", ev.target.value)))
            self.slot_v = g.add_vector2("Slot offset (m)", (0.0, 0.0), step=0.01,
                                        hint="Where this follower should sit relative to the leader")
            self.slot_v.on_update(self._cb(lambda ev: self.post("edit_selected", "slot", ev.target.value)))
            self.start_v = g.add_vector2("Start x, y (m)", (0.0, 0.0), step=0.05)
            self.start_v.on_update(self._cb(lambda ev: self.post("edit_selected", "start", ev.target.value)))
            self.heading_n = g.add_number("Start heading (deg)", 0.0, step=1.0)
            self.heading_n.on_update(self._cb(lambda ev: self.post("edit_selected", "heading", ev.target.value)))
            self.fol_bg = g.add_button_group("Followers", ("Add follower", "Remove selected"))
            self.fol_bg.on_click(self._cb(lambda ev: self.post(
                "add_follower" if ev.target.value.startswith("Add") else "remove_follower")))
            self.view_bg = g.add_button_group("Show", ("Trails", "Prediction", "Edges"))
            self.view_bg.on_click(self._cb(lambda ev: self.post("toggle_show", ev.target.value.lower())))
            self.view_bg2 = g.add_button_group("View", ("Whole run", "Formation", "Follow leader"),
                                               hint="Camera straight above the whole run, or close on the "
                                                    "formation; 'Follow leader' keeps the leader in view")
            self.view_bg2.on_click(self._cb(lambda ev: self.post("view", ev.target.value)))

    def _robot_options(self):
        return tuple(["Leader"] + [f"R{i + 1}" for i in range(len(self.preset.followers))])

    def _build_graph_tab(self):
        g = self.client.gui
        with self.tab_graph:
            self.graph_status_md = g.add_markdown("")
            g.add_markdown("**Adjacency A** (rows = receivers): in row Ri, button j● means "
                           f"Ri listens to Rj (arrow Rj → Ri). Click to toggle. Beyond {MATRIX_MAX} "
                           "followers: every receiver's list, and one row to edit at a time.")
            self.adj_folder = g.add_folder("A: who listens to whom", expand_by_default=True)
            g.add_markdown("**Pinning B**: the leader talks to the followers marked ●.")
            self.pin_folder = g.add_folder("B: leader → follower", expand_by_default=True)
            with g.add_folder("One edge (handy for many robots)", expand_by_default=True):
                opts = self._robot_options()
                self.edge_from = g.add_dropdown("From", opts, initial_value=opts[0])
                self.edge_to = g.add_dropdown("To", opts[1:], initial_value=opts[1])
                self.edge_btn = g.add_button("Toggle edge From → To", icon=viser.Icon.ARROW_RIGHT)
                self.edge_btn.on_click(self._cb(lambda ev: self.post("toggle_pair", self.edge_from.value,
                                                                     self.edge_to.value)))
            self.topo_bg = g.add_button_group("Topology", gd.TOPOLOGIES,
                                              hint="Chain: L→R1→R2→…; Ring: chain closed R_M→R1; "
                                                   "Complete: all pairs; Star: leader pins everyone")
            self.topo_bg.on_click(self._cb(lambda ev: self.post("topology", ev.target.value)))
        self.adj_rows: list = []          # button groups, one per shown row of A
        self.adj_row_idx: list[int] = []  # the receiver each of them edits
        self.adj_extra: list = []         # large formations: the in-neighbour list and the row chooser
        self.adj_sel = 0
        self.pin_bg = None
        self._build_graph_rows()

    def _adj_labels(self, i: int, A: np.ndarray):
        M = len(A)
        return tuple(("·" if j == i else ("●" if A[i, j] > 0 else "○")) + f"{j + 1}" for j in range(M))

    def _pin_labels(self, B):
        return tuple(("●" if b > 0 else "○") + f"{i + 1}" for i, b in enumerate(B))

    def _adj_list_text(self, A: np.ndarray) -> str:
        """Every receiver's in-neighbours, compact: 'R2 ← R1, R5 · R3 ← (none) · …'."""
        parts = []
        for i in range(len(A)):
            src = [f"R{j + 1}" for j in np.flatnonzero(A[i] > 0)]
            parts.append(f"R{i + 1}\u00a0←\u00a0" + (",\u00a0".join(src) if src else "(none)"))
        return " · ".join(parts)        # no-break spaces: an entry is not split over two lines

    def _build_graph_rows(self):
        g = self.client.gui
        for h in self.adj_rows + self.adj_extra:
            h.remove()
        self.adj_rows, self.adj_extra = [], []
        if self.pin_bg is not None:
            self.pin_bg.remove()
        A = gd.adjacency(self.preset)
        M = len(A)
        with self.adj_folder:
            if M <= MATRIX_MAX:
                self.adj_row_idx = list(range(M))
            else:       # M rows of M toggles would not fit (nor draw quickly): the list, and one row
                self.adj_sel = min(self.adj_sel, M - 1)
                names = tuple(f"R{i + 1}" for i in range(M))
                dd = g.add_dropdown("Edit row", names, initial_value=names[self.adj_sel],
                                    hint="The receiver whose incoming edges the toggles below edit")
                dd.on_update(self._cb(lambda ev: self.post("adj_row", ev.target.value)))
                self.adj_extra = [g.add_markdown(self._adj_list_text(A)), dd]
                self.adj_row_idx = [self.adj_sel]
            for k, i in enumerate(self.adj_row_idx):
                bg = g.add_button_group(f"R{i + 1} ←", self._adj_labels(i, A))
                bg.on_click(self._cb(lambda ev, k=k: self.post("toggle_edge", self.adj_row_idx[k],
                                                               ev.target.value)))
                self.adj_rows.append(bg)
        with self.pin_folder:
            self.pin_bg = g.add_button_group("Leader →", self._pin_labels(self.preset.graph.B))
            self.pin_bg.on_click(self._cb(lambda ev: self.post("toggle_pin", ev.target.value)))

    PARAMS = [
        # (label, path, kind, step, hint)
        ("Duration (s)", "duration", "float", 1.0, "Length of the run"),
        ("T: sampling period (s)", "mpc.T", "float", 0.01, "Structural: changing it resets the run"),
        ("N: prediction horizon", "mpc.N", "int", 1, "Structural: resets the run"),
        ("N_u: control horizon", "mpc.Nu", "int", 1, "1 <= N_u <= N. Structural: resets the run"),
        ("Q: error weight", "mpc.Q", "text", None, "e.g. 1e4"),
        ("R: increment weight", "mpc.R", "text", None, "e.g. 10; larger = smoother, slower"),
        ("alpha", "mpc.alpha", "float", 0.1, "Transform constant"),
        ("Transform frame", "mpc.frame", ("world", "leader_start"), None,
         "world: as in the paper (results depend on where the origin is); leader_start: relative to the "
         "leader's start. Resets the run"),
        ("v_max (m/s)", "limits.v_max", "float", 0.1, None),
        ("v_min (m/s)", "limits.v_min", "text", None, "Empty = -v_max"),
        ("omega_max (rad/s)", "limits.omega_max", "float", 0.1, None),
        ("dv_max (per step)", "limits.dv_max", "float", 0.1, "Bound on the u2 increment per step"),
        ("domega_max (per step)", "limits.domega_max", "float", 0.1, "Bound on the omega increment per step"),
        ("e_max", "limits.e_max", "float", 0.5, "Bound on every consensus error"),
        ("Leader v (m/s)", "leader.v", "float", 0.05, None),
        ("Leader omega (rad/s)", "leader.omega", "float", 0.05, "0 violates Assumption 1"),
        ("Scheme", "coordination.scheme", ("exchange", "hold", "drop"), None,
         "exchange: plans broadcast and re-solved; hold: neighbours' last inputs; drop: ignored"),
        ("Max rounds", "coordination.max_rounds", "int", 10, "Exchange rounds per step at most"),
        ("Exchange tol", "coordination.tol", "text", None, "Stop exchanging when plans change less"),
        ("Solver", "solver.method", ("gpnn", "exact"), None, "gpnn: the paper's neural network; exact: DAQP"),
        ("Solver tol", "solver.tol", "text", None, None),
        ("Max solver iterations", "solver.max_iter", "int", 1000, None),
        ("Warm start", "solver.warm_start", "bool", None, None),
    ]

    def _build_params_tab(self):
        g = self.client.gui
        self.param_widgets: dict[str, tuple] = {}
        groups = {"duration": "Run", "mpc": "MPC", "limits": "Limits", "leader": "Leader",
                  "coordination": "Coordination", "solver": "Solver"}
        folders = {}
        with self.tab_params:
            g.add_markdown("Weights, limits, leader twist, scheme and solver apply **live**; "
                           "T, N, N_u reset the run. Invalid values are refused.")
            for label, path, kind, step, hint in self.PARAMS:
                grp = groups[path.split(".")[0]]
                if grp not in folders:
                    folders[grp] = g.add_folder(grp, expand_by_default=grp in ("Run", "MPC", "Leader"))
                with folders[grp]:
                    val = self._get_path(path)
                    if isinstance(kind, tuple):
                        w = g.add_dropdown(label, kind, initial_value=kind[0] if val is None else str(val), hint=hint)
                    elif kind == "bool":
                        w = g.add_checkbox(label, bool(val), hint=hint)
                    elif kind == "text":
                        w = g.add_text(label, self._fmt(val), hint=hint)
                    elif kind == "int":
                        w = g.add_number(label, int(val), step=int(step), hint=hint)
                    else:
                        w = g.add_number(label, float(val), step=float(step), hint=hint)
                typed = kind in ("int", "float", "text")     # debounced: applied once typing pauses
                w.on_update(self._cb(lambda ev, label=label, path=path, kind=kind, typed=typed:
                                     self.post("param_typed" if typed else "param", label, path, kind,
                                               ev.target.value)))
                self.param_widgets[path] = (w, kind, label)

    @staticmethod
    def _fmt(v) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return f"{v:g}"
        return str(v)

    def _get_path(self, path: str):
        node = gd.to_dict(self.preset)
        for k in path.split("."):
            if not isinstance(node, dict) or k not in node:
                return None
            node = node[k]
        return node

    def _build_plots(self):
        g = self.client.gui
        if getattr(self, "plots", None):
            for h in self.plots.values():
                h.remove()
        self.plots = {}
        M = len(self.preset.followers)
        x_scale = {"x": uplot.Scale(time=False, auto=True)}
        fol = [uplot.Series(label=f"R{i + 1}", stroke=css(color(i)), width=2) for i in range(M)]
        tser = uplot.Series(label="t (s)")
        lim = dict(stroke="rgb(220,20,30)", width=1.5, dash=(6.0, 4.0))
        defs = {
            "e1": ("e1: heading consensus error (rad)", fol),
            "e2a": ("e2, z2 component (m)", fol),
            "e2b": ("e2, z3 component (m)", fol),
            "v": ("v (m/s) with limits", fol + [uplot.Series(label="v_max", **lim),
                                                uplot.Series(label="v_min", **lim)]),
            "w": ("omega (rad/s) with limits", fol + [uplot.Series(label="+omega_max", **lim),
                                                      uplot.Series(label="-omega_max", **lim)]),
            "shape": ("Shape error (m)", [uplot.Series(label="shape", stroke="rgb(30,30,30)", width=2)]),
            "iters": ("GPNN iterations per step", [
                uplot.Series(label="heading", stroke="rgb(31,119,180)", width=2),
                uplot.Series(label="lateral", stroke="rgb(255,127,14)", width=2)]),
            "rounds": ("Exchange rounds per step", [
                uplot.Series(label="heading", stroke="rgb(31,119,180)", width=2),
                uplot.Series(label="lateral", stroke="rgb(255,127,14)", width=2)]),
        }
        with self.tab_plots:
            for k, (title, series) in defs.items():
                data = tuple(np.zeros(1, np.float64) for _ in range(len(series) + 1))
                self.plots[k] = g.add_uplot(data, (tser, *series), title=title, scales=x_scale,
                                            axes=(uplot.Axis(label="t (s)"), uplot.Axis(size=64)),
                                            aspect=1.6)
        self._plot_dirty = True

    def _build_presets_tab(self):
        g = self.client.gui
        self.bundled = gd.bundled_presets()
        with self.tab_presets:
            self.preset_md = g.add_markdown("")
            self.name_t = g.add_text("Name", self.preset.name)
            self.name_t.on_update(self._cb(lambda ev: self.post("param_typed", "Name", "name", "str", ev.target.value)))
            self.desc_t = g.add_text("Description", self.preset.description, multiline=True)
            self.desc_t.on_update(self._cb(lambda ev: self.post("param_typed", "Description", "description", "str",
                                                                ev.target.value)))
            labels = tuple(lbl for lbl, _ in self.bundled) or ("(none found)",)
            first = self.preset.name if self.preset.name in labels else labels[0]
            self.bundled_dd = g.add_dropdown("Bundled", labels, initial_value=first)
            self.load_bundled_btn = g.add_button("Load bundled preset", icon=viser.Icon.FOLDER_OPEN,
                                                 disabled=not self.bundled)
            self.load_bundled_btn.on_click(self._cb(lambda ev: self.post("load_bundled", self.bundled_dd.value)))
            self.upload_btn = g.add_upload_button("Load JSON file", icon=viser.Icon.UPLOAD,
                                                  mime_type="application/json",
                                                  hint=f"At most {core.limits.GUI_MAX_UPLOAD_BYTES // 1024} KB, "
                                                       f"{GUI_MAX_FOLLOWERS} followers, "
                                                       f"{core.limits.GUI_MAX_STEPS} steps")

            async def on_upload(ev):
                if ev.client is None:
                    return
                f = ev.target.value
                self.post("upload", f.name, bytes(f.content))
            self.upload_btn.on_upload(on_upload)
            self.save_btn = g.add_button("Save JSON", icon=viser.Icon.DOWNLOAD)
            self.save_btn.on_click(self._cb(lambda ev: self.post("save")))
            self.csv_btn = g.add_button("Download run (CSV)", icon=viser.Icon.TABLE_EXPORT,
                                        hint="The run so far as trajectory.csv (the command line's format): "
                                             "t, robot, x, y, theta, v, omega, e1, e2_z2, e2_z3")
            self.csv_btn.on_click(self._cb(lambda ev: self.post("download_csv")))

    # ------------------------------------------------------------------ refresh (worker thread)

    def _refresh_all(self, skip: str | None = None):
        self._refresh_widgets(skip)
        self._refresh_graph()
        self._refresh_analysis()
        self._refresh_static_scene(skip)
        self._refresh_title()

    def _refresh_title(self):
        p = self.preset
        self.title_md.content = f"### {md_escape(p.name)}\n{len(p.followers)} followers · scheme " \
                                f"*{p.coordination.scheme}* · solver *{p.solver.method}*"
        desc = md_escape(p.description) if p.description else "*(no description)*"
        self.preset_md.content = f"**Current design:** {md_escape(p.name)}\n\n{desc}"

    def _refresh_widgets(self, skip: str | None = None):
        # A value typed but not applied yet (waiting for the typing pause) stays as typed: refreshing its
        # box from the old design would overwrite the user's text while the edit is still pending.
        pending = set(self._typed)
        for path, (w, kind, label) in self.param_widgets.items():
            if path == skip or path in pending:
                continue
            val = self._get_path(path)
            try:
                if isinstance(kind, tuple):
                    nv = kind[0] if val is None else str(val)
                elif kind == "bool":
                    nv = bool(val)
                elif kind == "text":
                    nv = self._fmt(val)
                elif kind == "int":
                    nv = int(val)
                else:
                    nv = float(val)
                if w.value != nv:
                    w.value = nv
            except Exception:
                pass
        if skip != "name" and "name" not in pending and self.name_t.value != self.preset.name:
            self.name_t.value = self.preset.name
        if skip != "description" and "description" not in pending and self.desc_t.value != self.preset.description:
            self.desc_t.value = self.preset.description
        opts = self._robot_options()
        if tuple(self.sel_dd.options) != opts:
            self.sel_dd.options = opts
        if tuple(self.edge_from.options) != opts:
            self.edge_from.options = opts
            self.edge_to.options = opts[1:]
        if self.selected >= len(self.preset.followers):
            self.selected = len(self.preset.followers) - 1
        want = "Leader" if self.selected < 0 else f"R{self.selected + 1}"
        if self.sel_dd.value != want:
            self.sel_dd.value = want
        if self.selected < 0:
            pose = self.preset.leader.pose
            self.slot_v.disabled = True
            off = (0.0, 0.0)
        else:
            f = self.preset.followers[self.selected]
            pose = f.pose
            self.slot_v.disabled = False
            off = tuple(round(x, 4) for x in f.offset)
        if skip != "sel_slot" and tuple(self.slot_v.value) != off:
            self.slot_v.value = off
        st = (round(pose[0], 4), round(pose[1], 4))
        if skip != "sel_start" and tuple(self.start_v.value) != st:
            self.start_v.value = st
        hd = round(math.degrees(pose[2]), 3)
        if skip != "sel_heading" and self.heading_n.value != hd:
            self.heading_n.value = hd
        mode = self.handles_mode
        at_start = self.sim.k == 0
        txt = {"Slots": "Drag the coloured **slot** handles (around the leader) to change the pattern; "
                        "works while running.",
               "Start poses": "Drag the square handle of a robot to move its **start position**; set its heading "
                              "with 'Start heading'." + ("" if at_start and not self.playing else
                                                         " Editing a start pose resets the run to t = 0."),
               "Off": "Handles hidden."}[mode]
        self.handles_md.content = f"Drag mode: **{mode}**. {txt}"
        show = self.show
        self.view_bg.options = tuple(f"{'☑' if show[k] else '☐'} {k.capitalize()}"
                                     for k in ("trails", "prediction", "edges"))

    def _refresh_graph(self):
        A = gd.adjacency(self.preset)
        for i, bg in zip(self.adj_row_idx, self.adj_rows):
            lab = self._adj_labels(i, A)
            if tuple(bg.options) != lab:
                bg.options = lab
            if bg.label != f"R{i + 1} ←":
                bg.label = f"R{i + 1} ←"
        if self.adj_extra:
            text = self._adj_list_text(A)
            if self.adj_extra[0].content != text:
                self.adj_extra[0].content = text
        lab = self._pin_labels(self.preset.graph.B)
        if self.pin_bg is not None and tuple(self.pin_bg.options) != lab:
            self.pin_bg.options = lab

    def spanning_text(self) -> str:
        un = core.graph.unreachable_followers(self.scenario.A, self.scenario.B)
        if not un:
            return "Spanning tree: **yes**, the leader reaches every follower."
        return ("**No spanning tree: the leader cannot reach " + ", ".join(f"R{i}" for i in un) + "**")

    def _refresh_analysis(self):
        sc = self.scenario
        try:
            an = analyze(sc)
            self.analysis = an
            lines = an.sentences(sc.scheme)
        except Exception as e:   # analysis must never break editing
            self.analysis = None
            lines = [f"Analysis failed: {e}"]
        un = set(core.graph.unreachable_followers(sc.A, sc.B))
        for i, nd in enumerate(self.robot_nodes):
            bad = (i + 1) in un
            nd["warn"].visible = bad
            nd["label"].text = f"R{i + 1} (!)" if bad else f"R{i + 1}"
        md = ["#### Design analysis"]
        md += [f"- {md_escape(s)}" for s in lines]
        if self.analysis is not None and self.analysis.f_eigenvalues is not None:
            ev = ", ".join(f"{e.real:.3g}" + (f"{e.imag:+.3g}j" if abs(e.imag) > 1e-9 else "")
                           for e in self.analysis.f_eigenvalues[:12])
            more = " …" if len(self.analysis.f_eigenvalues) > 12 else ""
            md.append(f"- Eigenvalues of F = L + B: {md_escape(ev)}{more}")
        self.analysis_md.content = "\n".join(md)
        st = self.spanning_text()
        self.graph_status_md.content = st
        self._status_dirty = True

    def _refresh_static_scene(self, skip: str | None = None):
        """Slots, start handles, body sizes: things that change with the design, not with time."""
        p = self.preset
        s = body_size(p)
        mode = self.handles_mode
        for i, f in enumerate(p.followers):
            sn = self.slot_nodes[i]
            if skip != f"slot{i}":
                sn["tc"].position = (f.offset[0], f.offset[1], Z_SLOT_GIZMO)
            st = self.start_nodes[i]
            if skip != f"start{i}":
                st["tc"].position = (f.pose[0], f.pose[1], Z_START_GIZMO)
            st["ghost"].wxyz = yaw_wxyz(f.pose[2])
            sn["tc"].visible = mode == "Slots"
            st["tc"].visible = mode == "Start poses" and not self.playing
            if abs(s - self.size) > 1e-9:
                self.robot_nodes[i]["body"].scale = s
                self.robot_nodes[i]["warn"].scale = 1.7 * s
                self.robot_nodes[i]["label"].position = (0, 0.55 * s, 0.05)
                sn["ghost"].scale = 1.3 * s
                st["ghost"].scale = s
        L = p.leader.pose
        if skip != "startL":
            self.start_leader["tc"].position = (L[0], L[1], Z_START_GIZMO)
        self.start_leader["ghost"].wxyz = yaw_wxyz(L[2])
        self.start_leader["tc"].visible = mode == "Start poses" and not self.playing
        if abs(s - self.size) > 1e-9:
            self.start_leader["ghost"].scale = s
            self.leader_body.scale = 1.15 * s
            self.leader_label.position = (0, 0.6 * s, 0.05)
            self.size = s
            self._edge_key = None
        self._scene_dirty = True

    # ------------------------------------------------------------------ history

    def _reset_history(self):
        self.hist = {k: deque(maxlen=HISTORY_CAP) for k in
                     ("t", "e1", "e2", "v", "w", "shape", "iters", "rounds")}
        self.cons_t: list[float] = []      # full (bounded by GUI_MAX_STEPS) for settling time
        self.cons_err: list[float] = []
        self.trails = [deque(maxlen=TRAIL_CAP) for _ in range(len(self.preset.followers) + 1)]
        self._record(None)

    def _record(self, info):
        sim = self.sim
        z, zL, e1, e2 = sim.controller.measure(sim.poses, sim.leader)
        h = self.hist
        h["t"].append(sim.t)
        h["e1"].append(np.asarray(e1, float).copy())
        h["e2"].append(np.asarray(e2, float).copy())
        h["v"].append(np.asarray(sim.controller.v_prev, float).copy())
        h["w"].append(np.asarray(sim.controller.omega_prev, float).copy())
        h["shape"].append(float(cmetrics.shape_error(sim.poses, self.scenario.offsets)))
        if info is None:
            h["iters"].append(np.zeros(2))
            h["rounds"].append(np.zeros(2))
        else:
            h["iters"].append(np.asarray(info.iterations, float))
            h["rounds"].append(np.asarray(info.rounds, float))
        ce = max(float(np.abs(e1).max(initial=0)), float(np.abs(e2).max(initial=0)))
        self.cons_t.append(sim.t)
        self.cons_err.append(ce)
        for i in range(len(sim.poses)):
            self.trails[i].append((float(sim.poses[i, 0]), float(sim.poses[i, 1])))
        self.trails[-1].append((float(sim.leader[0]), float(sim.leader[1])))
        self._plot_dirty = True
        return ce

    # ------------------------------------------------------------------ worker

    def _work(self):
        last_scene = last_trail = last_plot = last_status = 0.0
        anchor_wall = time.perf_counter()
        anchor_t = self.sim.t
        self._scene_dirty = self._status_dirty = True
        while not self.closed:
            try:
                timeout = 0.0 if self.playing else 0.04
                intents = []
                try:
                    intents.append(self.q.get(timeout=timeout) if timeout else self.q.get_nowait())
                    while True:
                        intents.append(self.q.get_nowait())
                except queue.Empty:
                    pass
                was_playing = self.playing
                for it in intents:
                    if it[0] == "stop":
                        return
                    if it[0] not in self._NO_FLUSH:
                        self._flush_typed(force=True)
                    self._handle(it)
                self._flush_typed()
                if self.playing and (not was_playing or getattr(self, "_reanchor", False)):
                    anchor_wall, anchor_t = time.perf_counter(), self.sim.t
                    self._reanchor = False
                if self.playing:
                    self._advance(anchor_wall, anchor_t)
                    now = time.perf_counter()
                    if self.speed != "max":
                        target = anchor_t + (now - anchor_wall) * float(self.speed[:-1])
                        if target - self.sim.t > 0.5:      # cannot keep up: do not build a debt
                            anchor_wall, anchor_t = now, self.sim.t
                if self.closed:          # the tab went away while this step ran: draw nothing more
                    return
                now = time.perf_counter()
                if self._scene_dirty or (self.playing and now - last_scene >= 1 / SCENE_HZ):
                    self._publish_scene(trails=now - last_trail >= 1 / TRAIL_HZ or not self.playing)
                    if now - last_trail >= 1 / TRAIL_HZ or not self.playing:
                        last_trail = now
                    last_scene = now
                    self._scene_dirty = False
                if self._plot_dirty and now - last_plot >= 1 / PLOT_HZ:
                    self._publish_plots()
                    last_plot = now
                if self._status_dirty or (self.playing and now - last_status >= 1 / STATUS_HZ):
                    self._publish_status()
                    last_status = now
                    self._status_dirty = False
                if self.playing:   # leave the GIL to the server thread (viser-notes G5)
                    time.sleep(0.004 if self.speed != "max" else 0.002)
            except Exception as e:
                self.playing = False
                self._log_error("running the session", e)
                time.sleep(0.1)

    def _advance(self, anchor_wall, anchor_t):
        budget_end = time.perf_counter() + 0.035
        speed = self.speed
        while self.playing and time.perf_counter() < budget_end:
            if speed != "max":
                target = anchor_t + (time.perf_counter() - anchor_wall) * float(speed[:-1])
                if self.sim.t >= target - 1e-12:
                    break
            if not self._step_once():
                break

    def _step_once(self) -> bool:
        sim = self.sim
        if sim.done:
            self._finish()
            return False
        try:
            info = sim.step()
        except Exception as e:
            self.playing = False
            self._log_error("simulating a step", e)
            return False
        if info is None:        # the engine stopped the run (numerical breakdown): report it below
            ce = float("nan")
        else:
            ce = self._record(info)
        self.sim_t, self.sim_k = sim.t, sim.k
        self.poses = sim.poses.copy()
        self._status_dirty = True
        base = max(self._err_base, cmetrics.CONVERGED_TOL)
        why = None
        if sim.stopped:
            why = f"Run stopped: {sim.stopped}"
        elif not math.isfinite(ce) or ce > self.scenario.e_max:
            why = (f"Run stopped at t = {sim.t:.2f} s: a consensus error ({ce:.3g}) exceeded "
                   f"e_max = {self.scenario.e_max:g}; the design diverges")
        elif sim.k >= 10 and ce > 2 * base:
            why = (f"Run stopped at t = {sim.t:.2f} s: the consensus errors grew from {base:.3g} to "
                   f"{ce:.3g} instead of decaying; the design diverges")
        if why is not None:
            self.playing = False
            self.message = why
            self.notify("The run diverged", why + ". Change the design and press Reset.", color="red",
                        seconds=None)
            self._refresh_static_scene()
            return False
        if sim.done:
            self._finish()
            return False
        return True

    def _finish(self):
        if self.playing or not self.message:
            self.playing = False
            self.message = f"Run finished at t = {self.sim.t:.1f} s."
            try:
                div, why = cmetrics.diverged(self.sim.result())
            except Exception:
                div, why = False, None
            if div:
                self.message = f"Run finished at t = {self.sim.t:.1f} s, but it diverged: {why}"
                self.notify("The run diverged", self.message, color="red", seconds=None)
            self._refresh_static_scene()
        self._status_dirty = True

    def _new_sim(self):
        self.sim = Simulation(self.scenario, history=HISTORY_CAP)   # bounded memory in endless runs
        self.sim_t, self.sim_k = 0.0, 0
        self.poses = self.sim.poses.copy()
        self.message = ""
        self._reset_history()
        self._err_base = self.cons_err[0] if self.cons_err else 0.0
        self._scene_dirty = self._status_dirty = True

    # ------------------------------------------------------------------ intents

    _NO_FLUSH = ("param_typed", "slot_drag", "start_drag", "speed", "sync_nowait")
    TYPING_PAUSE = 0.6   # s: a typed value is applied once the user stops typing this long

    def _flush_typed(self, force: bool = False):
        if not self._typed:
            return
        now = time.perf_counter()
        for path, (due, args) in list(self._typed.items()):
            if force or now >= due:
                del self._typed[path]
                self._on_param(*args)

    def _handle(self, it):
        kind = it[0]
        if kind == "param_typed":
            self._typed[it[2]] = (time.perf_counter() + self.TYPING_PAUSE, it[1:])
        elif kind == "sync":
            it[1].set()
        elif kind == "play":
            if self.sim.done:
                if self.sim.stopped:
                    self.notify("Run stopped", "This run diverged; press Reset to start again.", color="orange")
                    return
                self._new_sim()
            self.playing = True
            self._reanchor = True
            self.message = ""
            self._refresh_static_scene()
            self._refresh_widgets()
        elif kind == "pause":
            self.playing = False
            self._refresh_static_scene()
            self._status_dirty = True
        elif kind == "step":
            self.playing = False
            if self.sim.done and not self.sim.stopped:
                self._new_sim()
            self._step_once()
            self._refresh_static_scene()
        elif kind == "reset":
            self.playing = False
            self._new_sim()
            self._refresh_static_scene()
            self._refresh_widgets()
        elif kind == "speed":
            if it[1] in SPEEDS:
                self.speed = it[1]
                self._reanchor = True
                if self.speed_dd.value != it[1]:
                    self.speed_dd.value = it[1]
        elif kind == "handles":
            if it[1] in ("Slots", "Start poses", "Off"):
                self.handles_mode = it[1]
                self._refresh_static_scene()
                self._refresh_widgets()
        elif kind == "toggle_show":
            key = it[1].split()[-1].lower()
            if key in self.show:
                self.show[key] = not self.show[key]
                self._refresh_widgets()
                self._scene_dirty = True
                if key == "prediction":
                    self.pred_h.visible = self.show[key] and self.pred_result is not None
        elif kind == "fit":
            self.follow = False
            self.fit_view()
        elif kind == "view":
            v = it[1]
            self.follow = v == "Follow leader"
            self.fit_view({"Whole run": "run", "Formation": "formation"}.get(v, "follow"))
            vi = self.view_info
            look = np.asarray(vi["look_at"], float)
            self._follow_ref = (look - np.r_[np.asarray(self.sim.leader[:2], float), 0.0],
                                np.array([0.0, -0.01 * vi["height"], vi["height"]]))
        elif kind == "select":
            v = it[1]
            self.selected = -1 if v == "Leader" else int(v[1:]) - 1
            self._refresh_widgets()
        elif kind == "slot_drag":
            self._on_slot_drag(*it[1:])
        elif kind == "start_drag":
            self._on_start_drag(*it[1:])
        elif kind == "edit_selected":
            self._on_edit_selected(it[1], it[2])
        elif kind == "param":
            self._on_param(*it[1:])
        elif kind == "toggle_edge":
            i, lab = it[1], it[2]
            j = int(re.sub(r"\D", "", lab)) - 1
            if j == i:
                return
            self._try_edit(lambda p: gd.toggle_edge(p, i, j), "Graph")
        elif kind == "adj_row":
            names = [f"R{k + 1}" for k in range(len(self.preset.followers))]
            if self.adj_extra and it[1] in names:
                self.adj_sel = names.index(it[1])
                self.adj_row_idx[0] = self.adj_sel
                self._refresh_graph()
        elif kind == "toggle_pair":
            src, dst = it[1], it[2]
            M = len(self.preset.followers)
            names = [f"R{k + 1}" for k in range(M)]
            if dst not in names or (src != "Leader" and src not in names):
                return
            i = names.index(dst)
            if src == "Leader":
                self._try_edit(lambda p: gd.toggle_pin(p, i), "Pinning B")
            else:
                j = names.index(src)
                self._try_edit(lambda p: gd.toggle_edge(p, i, j), f"Edge {src} → {dst}")
        elif kind == "toggle_pin":
            j = int(re.sub(r"\D", "", it[1])) - 1
            self._try_edit(lambda p: gd.toggle_pin(p, j), "Pinning B")
        elif kind == "topology":
            self._try_edit(lambda p: gd.set_topology(p, it[1]), "Topology")
        elif kind == "add_follower":
            if len(self.preset.followers) >= GUI_MAX_FOLLOWERS:
                self.notify("Refused: add follower", f"followers: the browser designer allows at most "
                            f"{GUI_MAX_FOLLOWERS} followers", color="red")
                return
            if self._try_edit(gd.add_follower, "Add follower"):
                self.selected = len(self.preset.followers) - 1
                self._refresh_widgets()
        elif kind == "remove_follower":
            if self.selected < 0:
                self.notify("Nothing removed", "Select a follower (R1, R2, ...) in 'Robot' first; the leader "
                            "cannot be removed.", color="orange")
                return
            i = self.selected
            self._try_edit(lambda p: gd.remove_follower(p, i), "Remove follower")
        elif kind == "load_bundled":
            label = it[1]
            match = [path for lbl, path in self.bundled if lbl == label]   # only files we found ourselves
            if not match:
                self.notify("Refused: bundled preset", "Unknown preset.", color="red")
                return
            try:
                p = gd.validate(match[0].read_bytes())
            except (OSError, PresetError) as e:
                errs = e.errors if isinstance(e, PresetError) else [str(e)]
                self.notify("Could not load the preset", "\n".join(errs), color="red")
                return
            self._set_design(p, "load")
            self.notify("Preset loaded", p.name, color="green", seconds=4)
        elif kind == "upload":
            name, content = it[1], it[2]
            try:
                p = gd.parse_upload(content)
            except PresetError as e:
                self.notify(f"Refused: {name}", "The file was not loaded; the design is unchanged.\n"
                            + "\n".join(e.errors[:12]) + ("\n…" if len(e.errors) > 12 else ""),
                            color="red", seconds=None)
                return
            self._set_design(p, "load")
            self.notify("Preset loaded", f"{name}: {p.name}", color="green", seconds=4)
        elif kind == "save":
            data = self.preset.to_json().encode("utf-8")
            self.client.send_file_download(safe_filename(self.preset.name), data, save_immediately=True)
        elif kind == "download_csv":
            res = self.sim.result()
            if res.steps == 0:
                self.notify("Nothing to download yet", "Press Play or Step first: the file holds the run so far.",
                            color="blue", seconds=5)
                return
            data = trajectory_csv(res).encode("utf-8")
            self.client.send_file_download(safe_filename(self.preset.name, "-run.csv"), data,
                                           save_immediately=True)
            if res.t[0] > 0:      # the session keeps the last HISTORY_CAP periods of an endless run
                self.notify("Run downloaded (the last part)", f"t = {res.t[0]:.1f} to {res.t[-1]:.1f} s: the "
                            f"designer keeps the last {HISTORY_CAP} periods; the command line's `run` writes "
                            "whole runs.", color="blue", seconds=8)

    def _try_edit(self, fn, what: str, skip: str | None = None, drag: bool = False) -> bool:
        try:
            new = fn(self.preset)
        except PresetError as e:
            self.notify(f"Refused: {what}", "The design is unchanged.\n" + "\n".join(e.errors), color="red")
            self._refresh_widgets()
            self._refresh_static_scene()
            return False
        except (ValueError, TypeError) as e:
            self.notify(f"Refused: {what}", f"The design is unchanged.\n{e}", color="red")
            self._refresh_widgets()
            self._refresh_static_scene()
            return False
        self._set_design(new, "edit", skip=skip, drag=drag)
        return True

    def _on_param(self, label, path, kind, value):
        try:
            if kind == "text":
                s = str(value).strip()
                if path == "limits.v_min" and s == "":
                    value = None
                else:
                    value = float(s)
                    if not math.isfinite(value):
                        raise ValueError
            elif kind == "int":
                fv = float(value)
                if not fv.is_integer():
                    raise ValueError
                value = int(fv)
            elif kind == "float":
                value = float(value)
        except (TypeError, ValueError):
            self.notify(f"Refused: {label}", f"{path}: '{value}' is not a valid number. The design is unchanged.",
                        color="red")
            self._refresh_widgets()
            return
        if value is None:
            def fn(p):
                return gd.edit(p, lambda d: d["limits"].pop("v_min", None))
        else:
            def fn(p):
                return gd.set_field(p, path, value)
        self._try_edit(fn, label, skip=path)

    def _on_edit_selected(self, what, value):
        i = self.selected
        if what == "slot":
            if i < 0:
                return
            self._try_edit(lambda p: gd.set_offset(p, i, value), "Slot offset", skip="sel_slot")
        elif what == "start":
            self._try_edit(lambda p: gd.set_start_xy(p, None if i < 0 else i, value), "Start x, y",
                           skip="sel_start")
        elif what == "heading":
            try:
                th = math.radians(float(value))
            except (TypeError, ValueError):
                self.notify("Refused: Start heading", "Not a number.", color="red")
                return
            self._try_edit(lambda p: gd.set_start_heading(p, None if i < 0 else i, th), "Start heading",
                           skip="sel_heading")

    def _on_slot_drag(self, i, phase, xy, t_event):
        self.drag_events.append((phase, i))
        if i >= len(self.preset.followers):
            return
        cur = self.preset.followers[i].offset
        # The client's drag keeps the grabbed point under the mouse in the world and reports it relative
        # to /slots; if /slots went on following the leader during the drag, the leader's travel would be
        # taken off the new offset (measured: a 0.36 m drag landed 1.1 m away). So /slots holds still
        # while a slot is dragged in a fixed view (in the follow view camera and /slots move together).
        if phase == "start":
            self.slots_held.add(i)
            return
        if phase == "end":
            self.slots_held.discard(i)
        if abs(cur[0] - xy[0]) > 1e-12 or abs(cur[1] - xy[1]) > 1e-12:
            if not self._try_edit(lambda p: gd.set_offset(p, i, xy), "Slot", skip=f"slot{i}", drag=True):
                return
        if phase == "end":
            gen = self._request_prediction()
            self._drag_end_pending = (gen, t_event)
        elif time.perf_counter() - self._last_drag_pred >= PRED_DRAG_INTERVAL:
            self._request_prediction()

    def _on_start_drag(self, i, phase, xy, t_event):
        if phase == "start":
            return
        if i is not None and i >= len(self.preset.followers):
            return
        node = self.preset.leader if i is None else self.preset.followers[i]
        if abs(node.pose[0] - xy[0]) > 1e-12 or abs(node.pose[1] - xy[1]) > 1e-12:
            self._try_edit(lambda p: gd.set_start_xy(p, i, xy), "Start pose",
                           skip="startL" if i is None else f"start{i}", drag=True)
        if phase == "end":
            self._request_prediction()
        elif time.perf_counter() - self._last_drag_pred >= PRED_DRAG_INTERVAL:
            self._request_prediction()

    def _set_design(self, new: Preset, source: str, skip: str | None = None, drag: bool = False):
        old = self.preset
        self.preset = new
        self.scenario = Scenario.from_preset(new)
        structural = gd.structural_change(old, new)
        resized = len(old.followers) != len(new.followers)
        if source == "load" or structural or self.sim.k == 0 or gd.start_changed(old, new):
            if self.sim.k > 0 and source != "load":
                why = "the robot count, N, N_u or T changed" if structural else "a start pose changed"
                self.notify("Run reset to t = 0", f"{why}; press Play to run the new design.", color="blue",
                            seconds=5)
            if source == "load" or structural or gd.start_changed(old, new):
                self.playing = False
            self._new_sim()
        else:
            try:
                self.sim.reconfigure(self.scenario)
                # a live change may move the goal: judge growth from here on
                z, zL, e1, e2 = self.sim.controller.measure(self.sim.poses, self.sim.leader)
                self._err_base = max(self._err_base, float(np.abs(e1).max(initial=0)),
                                     float(np.abs(e2).max(initial=0)))
            except ValueError:
                self.playing = False
                self._new_sim()
        if resized or source == "load":
            self._build_robot_nodes()
            self._build_graph_rows()
            self._build_plots()
            self.trails = [deque(maxlen=TRAIL_CAP) for _ in range(len(new.followers) + 1)]
            self._reset_history()
        self._refresh_all(skip)
        if source == "load":
            self.pred_result = None
            self.fit_view()
        if not drag:
            self._request_prediction()

    def _request_prediction(self) -> int:
        self._last_drag_pred = time.perf_counter()
        gen = self.predictor.request(self.scenario)
        self.pred_gen_requested = gen
        try:
            self.pred_md.content = "*Predicted run: computing…*"
        except Exception:
            pass
        return gen

    # ------------------------------------------------------------------ publishing

    def _publish_scene(self, trails: bool):
        sim = self.sim
        poses = sim.poses
        L = sim.leader
        M = len(poses)
        if M != len(self.robot_nodes):
            return
        with self.client.atomic():
            self.leader_frame.position = (float(L[0]), float(L[1]), 0.0)
            self.leader_body.wxyz = yaw_wxyz(L[2])
            if self.follow or not self.slots_held:
                self.slot_root.position = (float(L[0]), float(L[1]), 0.0)
            for i, nd in enumerate(self.robot_nodes):
                nd["frame"].position = (float(poses[i, 0]), float(poses[i, 1]), 0.0)
                nd["body"].wxyz = yaw_wxyz(poses[i, 2])
            self._publish_edges(poses, L)
            if self.follow and self._follow_ref is not None:
                # absolute pose every frame: relative updates would be lost to the client's camera echoes
                look_off, cam_off = self._follow_ref
                look = np.r_[np.asarray(L[:2], float), 0.0] + look_off
                try:
                    cam = self.client.camera
                    cam.position = tuple(look + cam_off)
                    cam.look_at = tuple(look)
                except Exception:
                    pass
            if trails:
                if self.show["trails"]:
                    paths = [np.array(tr) for tr in self.trails]
                    cols = [color(i) for i in range(M)] + [LEADER_COLOR]
                    seg, cs, ok = _segments(paths, cols, Z_TRAIL)
                    self.trail_h.points = seg
                    self.trail_h.colors = cs
                    self.trail_h.visible = ok
                else:
                    self.trail_h.visible = False

    def _publish_edges(self, poses, L):
        sc = self.scenario
        A, B = sc.A, sc.B
        key = (A.tobytes(), B.tobytes(), self.size)
        pts, cols = [], []
        s = self.size
        xy = poses[:, :2]
        for i in range(len(A)):
            for j in range(len(A)):
                if A[i, j] > 0:
                    pts.append((xy[j], xy[i], A[j, i] > 0))
                    cols.append(color(j))
            if B[i] > 0:
                pts.append((np.asarray(L[:2]), xy[i], False))
                cols.append(LEADER_COLOR)
        if not pts or not self.show["edges"]:
            if self.edges_h is not None:
                self.edges_h.visible = False
            return
        arr = np.zeros((len(pts), 2, 3), np.float32)
        for k, (a, b, both) in enumerate(pts):
            d = np.asarray(b) - np.asarray(a)
            n = float(np.hypot(*d))
            if n < 1e-9:
                u = np.array([1.0, 0.0])
            else:
                u = d / n
            r = min(0.55 * s, 0.3 * n)
            perp = np.array([u[1], -u[0]]) * (0.18 * s if both else 0.0)
            arr[k, 0, :2] = np.asarray(a) + u * r + perp
            arr[k, 1, :2] = np.asarray(b) - u * r + perp
            arr[k, :, 2] = Z_EDGE
        carr = np.array(cols, np.uint8)
        if self.edges_h is None:
            self.edges_h = self.client.scene.add_arrows("/edges", arr, carr, shaft_radius=0.045 * s,
                                                        head_radius=0.13 * s, head_length=0.3 * s)
            self._edge_key = key
        else:
            if self._edge_key != key:
                self.edges_h.shaft_radius = 0.045 * s
                self.edges_h.head_radius = 0.13 * s
                self.edges_h.head_length = 0.3 * s
                self._edge_key = key
            self.edges_h.points = arr
            self.edges_h.colors = carr
        self.edges_h.visible = True

    def _publish_plots(self):
        h = self.hist
        n = len(h["t"])
        if n == 0:
            return
        idx = _decimate(n, PLOT_POINTS)
        t = np.asarray(h["t"], np.float64)[idx]
        sc = self.scenario
        M = sc.M
        e1 = np.asarray(h["e1"])[idx]
        e2 = np.asarray(h["e2"])[idx]
        v = np.asarray(h["v"])[idx]
        w = np.asarray(h["w"])[idx]
        if e1.shape[1] != M or len(self.plots["e1"].data) != M + 1:
            return

        def cols(a):
            return tuple(np.ascontiguousarray(a[:, i], np.float64) for i in range(a.shape[1]))
        one = np.ones(len(t))
        e1 = self._unit("e1", e1)
        e2a = self._unit("e2a", e2[:, :, 0])
        e2b = self._unit("e2b", e2[:, :, 1])
        self.plots["e1"].data = (t, *cols(e1))
        self.plots["e2a"].data = (t, *cols(e2a))
        self.plots["e2b"].data = (t, *cols(e2b))
        self.plots["v"].data = (t, *cols(v), one * sc.v_max, one * sc.v_min)
        self.plots["w"].data = (t, *cols(w), one * sc.omega_max, -one * sc.omega_max)
        self.plots["shape"].data = (t, self._unit("shape", np.asarray(h["shape"], np.float64)[idx]))
        it = np.asarray(h["iters"], np.float64)[idx]
        ro = np.asarray(h["rounds"], np.float64)[idx]
        self.plots["iters"].data = (t, it[:, 0].copy(), it[:, 1].copy())
        self.plots["rounds"].data = (t, ro[:, 0].copy(), ro[:, 1].copy())
        self._plot_dirty = False

    PLOT_TITLES = {"e1": ("e1: heading consensus error", "rad"), "e2a": ("e2, z2 component", "m"),
                   "e2b": ("e2, z3 component", "m"), "shape": ("Shape error", "m")}

    def _unit(self, key, a):
        """uPlot prints at most 3 decimals: show small errors in milli- or micro-units."""
        a = np.asarray(a, np.float64)
        fin = np.abs(a[np.isfinite(a)])
        m = float(fin.max()) if fin.size else 0.0
        f, pre = (1.0, "") if m >= 0.05 or m == 0 else ((1e3, "m") if m >= 5e-5 else (1e6, "µ"))
        base, unit = self.PLOT_TITLES[key]
        title = f"{base} ({pre}{unit})"
        h = self.plots[key]
        if h.title != title:
            h.title = title
        return a * f

    def _publish_status(self):
        sim = self.sim
        sc = self.scenario
        state = "running" if self.playing else ("finished" if sim.done and not sim.stopped else
                                                ("stopped (diverged)" if sim.stopped else
                                                 ("ready" if sim.k == 0 else "paused")))
        lines = [f"**t = {sim.t:.1f} s** / {sc.duration:g} s · {state}" +
                 (f" · speed {self.speed}" if self.playing else ""),
                 self.spanning_text()]
        if self.message:
            lines.append(f"**{md_escape(self.message)}**")
        self.status_md.content = "\n\n".join(lines)
        # live metrics
        shape = self.hist["shape"][-1] if self.hist["shape"] else float("nan")
        st = cmetrics.settling_time(np.asarray(self.cons_t), np.asarray(self.cons_err), 1e-2) \
            if len(self.cons_t) > 1 else None
        ce = self.cons_err[-1] if self.cons_err else float("nan")
        self.metrics_md.content = (
            "#### This run so far\n"
            f"- t = {sim.t:.2f} s, step {sim.k} of {sc.steps}\n"
            f"- shape error now: {shape:.3g} m\n"
            f"- largest consensus error now: {ce:.3g}\n"
            f"- settling time (all errors < 1e-2 from then on): "
            f"{'not yet' if st is None or sim.k == 0 else f'{st:.1f} s (so far)'}")

    def _draw_prediction(self, res, gen):
        if gen < self.pred_gen_drawn:
            return
        M = res.poses.shape[1]
        if M != len(self.preset.followers):
            return
        idx = _decimate(len(res.t), PRED_POINTS)
        paths = [res.poses[idx, i, :2] for i in range(M)] + [res.leader[idx, :2]]
        paths = [p[np.isfinite(p).all(axis=1)] for p in paths]
        paths = [p[np.abs(p).max(axis=1) < 1e5] for p in paths]
        cols = [lighten(color(i), 0.3) for i in range(M)] + [lighten(LEADER_COLOR, 0.35)]
        seg, cs, ok = _segments(paths, cols, Z_PRED)
        with self.client.atomic():
            self.pred_h.points = seg
            self.pred_h.colors = cs
            self.pred_h.visible = ok and self.show["prediction"]
        now = time.perf_counter()
        self.pred_gen_drawn = gen
        self.pred_drawn_at = now
        self.pred_result = res
        pend = self._drag_end_pending
        if pend is not None and gen >= pend[0]:
            self.latencies.append(now - pend[1])
            self._drag_end_pending = None
        # words
        try:
            summ = cmetrics.summarize(res)
            div, why = cmetrics.diverged(res)
            st = summ["settling_time"]["1e-2"]
            fin = summ["final"]
            if div:
                head = f"**Predicted run: diverges** ({md_escape(why)})"
            elif summ["converged"]:
                head = "**Predicted run: converges**"
            else:
                head = "**Predicted run: does not fully converge**"
            self.pred_md.content = (
                f"#### Predicted run (thin lines)\n{head}\n"
                f"- final shape error {fin['shape_error']:.3g} m, largest |v| {summ['max']['v']:.3g} m/s\n"
                f"- consensus errors < 1e-2 from {'never' if st is None else f'{st:.1f} s'}\n"
                f"- limit violations: {summ['violations']} steps; computed in {res.wall_time_s:.2f} s")
        except Exception as e:
            self.pred_md.content = f"Predicted run finished ({md_escape(str(e))})"


# ----------------------------------------------------------------------------- designer

class Designer:
    """The viser server and one Session per connected browser tab."""

    def __init__(self, preset: Preset, host: str = "127.0.0.1", port: int = 8080):
        self.preset = preset
        self.server = viser.ViserServer(host=host, port=port, label="Formation Designer")
        self.port = int(self.server.get_port())
        self.host = host
        self.sessions: dict[int, Session] = {}
        self._lock = threading.Lock()
        self.server.scene.configure_environment_map(None)
        self.server.gui.configure_theme(show_share_button=False, control_width="large")
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        # The compiled kernels load (or, on a fresh machine, compile: ~10 s) on first use; do it now,
        # not when the first student presses Play.
        threading.Thread(target=_warm_up, args=(preset,), daemon=True, name="kernel-warm-up").start()

    @property
    def url(self) -> str:
        h = self.host
        if h in ("0.0.0.0", "::", ""):
            h = "localhost"
        if ":" in h:
            h = f"[{h}]"
        return f"http://{h}:{self.port}/"

    def _on_connect(self, client: viser.ClientHandle):
        try:
            s = Session(self, client, self.preset)
        except Exception:
            traceback.print_exc()
            return
        with self._lock:
            self.sessions[client.client_id] = s
        if client.client_id not in self.server.get_clients():   # the tab closed while we were building
            self._on_disconnect(client)

    def _on_disconnect(self, client: viser.ClientHandle):
        with self._lock:
            s = self.sessions.pop(client.client_id, None)
        if s is not None:
            s.close()

    def stop(self):
        with self._lock:
            ss = list(self.sessions.values())
            self.sessions.clear()
        for s in ss:
            s.close()
        self.server.stop()


def _warm_up(preset: Preset) -> None:
    try:
        sc = Scenario.from_preset(preset)
        core.simulate(sc, duration=3 * sc.T)
    except Exception:
        traceback.print_exc()


def _is_local(host: str) -> bool:
    return host in ("127.0.0.1", "localhost", "::1")


def serve(preset_path: str | None = None, host: str = "127.0.0.1", port: int = 8080,
          open_browser: bool = False, block: bool = True) -> Designer:
    """Start the designer; load preset_path (default: the paper's Section VI case)."""
    path = Path(preset_path) if preset_path is not None else gd.DEFAULT_PRESET
    p = core.read_preset(path)
    errs = gd.gui_limit_errors(p)
    if errs:
        raise PresetError(errs)
    d = Designer(p, host=host, port=port)
    if port not in (0, d.port):
        print(f"Port {port} is busy; the designer uses port {d.port} instead.")
    if not _is_local(host):
        print(f"WARNING: the designer listens on {host}: it is open to the network. Anyone who can reach "
              f"this machine can use it. Use --host 127.0.0.1 to keep it local.")
    print(f"Formation Designer: open {d.url} in a browser (preset: {p.name})")
    sys.stdout.flush()
    if open_browser:
        import webbrowser
        threading.Thread(target=webbrowser.open, args=(d.url,), daemon=True).start()
    if block:
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            print("Stopping.")
            d.stop()
    return d
