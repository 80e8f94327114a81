"""Everything one tab shows: the scene and the panels, and how data reach their handles.

Built once per client; the session's worker is the only caller. Updates that belong together are
sent in one ``client.atomic()`` block.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from core import Preset, Result, Scenario, metrics
from core.analysis import Analysis

from . import camera
from .design_edits import bundled_presets
from .live import HISTORY_CAP, LiveRun, decimate
from .network_look import network_status
from .network_view import NetworkOverlay
from .page_css import PRESENTATION_CSS, READABLE_CSS
from .panels.analysis import AnalysisPanel
from .panels.design import DesignPanel
from .panels.glance import WidePlots
from .panels.graph import GraphPanel, spanning_text
from .panels.help import HelpPanel
from .panels.keys import KeyMap
from .panels.lesson import LessonPanel
from .panels.params import ParamsPanel
from .panels.plots import PlotsPanel
from .panels.presets import PresetsPanel
from .panels.run_bar import RunBar
from .panels.share import SharePanel
from .panels.timeline import TimelinePanel
from .panels.visibility import VisibilityProbe
from .panels.wiring import Wiring
from .scene import ClickCallback, DragCallback, SceneView
from .state import ViewState
from .text import robot_name
from .timeline_view import TimelineOverlay

PRED_POINTS = 800        # points drawn per predicted path
EMPHASIS = 1.35          # presentation mode: bodies, arrows and lines this much thicker (1.6 made the paper's
                         # pentagon of 0.25 m overlap itself)


@dataclass
class Panels:
    """The panel's parts, top to bottom and tab by tab."""
    run: RunBar
    design: DesignPanel
    graph: GraphPanel
    params: ParamsPanel
    analysis: AnalysisPanel
    plots: PlotsPanel
    presets: PresetsPanel
    help: HelpPanel
    share: SharePanel
    timeline: TimelinePanel
    wide: WidePlots
    lesson: LessonPanel


def build_panels(gui: viser.GuiApi, wiring: Wiring, p: Preset, speed: str) -> Panels:
    """The panel of one client: run bar on top, then the tabs, each built once."""
    gui.configure_theme(control_width="large", show_share_button=False, dark_mode=False, brand_color=(30, 100, 190))
    gui.set_panel_label("Formation Designer")
    run = RunBar(gui, wiring, speed)
    VisibilityProbe(gui, wiring)
    KeyMap(gui, wiring)
    tabs = gui.add_tab_group()
    M = len(p.followers)
    with tabs.add_tab("Design", viser.Icon.PENCIL):
        design = DesignPanel(gui, wiring, M)
    with tabs.add_tab("Graph", viser.Icon.TOPOLOGY_STAR):
        graph = GraphPanel(gui, wiring, M)
    with tabs.add_tab("Timeline", viser.Icon.CLOCK_EDIT):
        timeline = TimelinePanel(gui, wiring, M)
    with tabs.add_tab("Parameters", viser.Icon.ADJUSTMENTS):
        params = ParamsPanel(gui, wiring, p)
    with tabs.add_tab("Analysis", viser.Icon.REPORT_ANALYTICS):
        analysis = AnalysisPanel(gui)
    plots_tab = tabs.add_tab("Plots", viser.Icon.CHART_LINE)
    with plots_tab:
        plots = PlotsPanel(gui, wiring, plots_tab)
    with tabs.add_tab("Presets", viser.Icon.FILE):
        presets = PresetsPanel(gui, wiring, p, bundled_presets())
    with tabs.add_tab("Share", viser.Icon.SHARE):
        share = SharePanel(gui, wiring)
    with tabs.add_tab("Help", viser.Icon.HELP):
        help_ = HelpPanel(gui)
    with tabs.add_tab("Lesson", viser.Icon.SCHOOL):
        lesson = LessonPanel(gui, wiring)
    return Panels(run, design, graph, params, analysis, plots, presets, help_, share, timeline, WidePlots(gui),
                  lesson)


def prediction_paths(res: Result) -> list[np.ndarray]:
    """The predicted run's paths, followers then the leader, (n, 2) m, decimated, runaway parts cut."""
    idx = decimate(len(res.t), PRED_POINTS)
    paths = [res.poses[idx, i, :2] for i in range(res.poses.shape[1])] + [res.leader[idx, :2]]
    paths = [q[np.isfinite(q).all(axis=1)] for q in paths]
    return [q[np.abs(q).max(axis=1) < 1e5] for q in paths]


def compared(res: Result | None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """What the plots compare of a whole run: (t (n,) s, largest consensus error (n,), shape error (n,) m)."""
    if res is None:
        return None
    return res.t, metrics.consensus_error(res), metrics.shape_error(res.poses, res.scenario.offsets)


def slack_at(sim, upto: int | None) -> np.ndarray:
    """The followers (M,) bool whose safety cluster needed slack in the step at sample upto of the record (the
    step from that sample on; None: the last step taken)."""
    rec = sim.history("slacked")
    if not len(rec):
        return np.zeros(sim.scenario.M, bool)
    return np.asarray(rec[-1 if upto is None else min(upto, len(rec) - 1)], bool)


class Views:
    """The scene (``scene``) and the panels (``panels``) of one client."""

    def __init__(self, client: viser.ClientHandle, wiring: Wiring, on_drag: DragCallback, on_click: ClickCallback,
                 p: Preset, speed: str):
        self.client = client
        self.scene = SceneView(client.scene, on_drag, on_click, wiring.allowed)
        self.network = NetworkOverlay(client.scene)       # faded links down, range circle (imperfect network)
        self.timeline = TimelineOverlay(client.scene)     # the leader's planned path and the changes on it
        self.readable_css = client.gui.add_html(READABLE_CSS)      # no text under 14 px (a back row at 1600 x 900)
        self.presentation_css = client.gui.add_html(PRESENTATION_CSS, visible=False)
        self.panels = build_panels(client.gui, wiring, p, speed)
        self.fit: camera.CameraFit | None = None
        self.grid: camera.Grid | None = None           # the ground grid as last laid out
        self._marks: tuple[int, int] = (0, 0)          # contact marks drawn: (how many, id of the run's list)
        self._scale_at: tuple[float, float] | None = None   # the scale bar's place by the leader (follow view)
        self._scale_world: tuple[float, float] | None = None   # or in the world (a camera that stays put)

    def rebuild(self, p: Preset, sc: Scenario, view: ViewState) -> None:
        """New per-robot scene nodes, graph toggles and plots (a new robot count or a loaded preset);
        sc is p's Scenario."""
        view.held.clear()            # a drag of a removed gizmo never ends
        self.scene.rebuild(p)
        self.panels.graph.rebuild(sc.A, sc.B, view.adj_row)
        self.panels.plots.rebuild(len(p.followers))
        if self.panels.wide.on:
            self.panels.wide.plots.rebuild(len(p.followers))

    def set_presentation(self, on: bool, p: Preset) -> None:
        """Presentation mode on or off: the page's text and the scene's bodies, arrows, lines and labels."""
        self.presentation_css.visible = on
        self.scene.set_emphasis(EMPHASIS if on else 1.0)
        self.panels.plots.aspect = 2.2 if on else 1.6
        self.panels.plots.axis_font = "16px system-ui, sans-serif" if on else None
        self.set_wide(self.panels.wide.on, on, len(p.followers))     # the main panel's width, the plots' sizes

    def set_wide(self, on: bool, presenting: bool, M: int) -> None:
        """The wide plots view (on: four plots beside the scene), in presentation mode's sizes (presenting)."""
        pn = self.panels
        pn.wide.set_style(presenting, pn.plots.axis_font, pn.plots.log)
        pn.wide.layout(on, presenting, M)

    def show_design(self, p: Preset, sc: Scenario, view: ViewState, playing: bool, at_start: bool,
                    pending: set[str], undo: tuple[int, int]) -> None:
        """Every panel and the design's part of the scene, from the design and the view state."""
        pn = self.panels
        with self.client.atomic():
            pn.run.show_title(p)
            pn.design.show_design(p, view.selected, view.obstacle)
            pn.design.show_modes(view.drag_mode, not (at_start and not playing), view.show)
            pn.design.show_legend(None if self.grid is None else self.grid.cell, undo,
                                  None if view.edge_from == "none" else robot_name(view.edge_from),
                                  p.safety is not None)
            pn.graph.show(sc.A, sc.B, view.adj_row)
            pn.timeline.show(p, sc, view.event)
            self.timeline.show(p, sc)
            pn.params.show(p, pending)
            pn.presets.show(p, pending)
            self.scene.show_design(p, view.drag_mode, playing, view.held)
            self._show_scale(sc)

    def show_analysis(self, an: Analysis | None, lines: list[str]) -> None:
        """The analysis in words; unreachable followers ringed in the scene."""
        self.panels.analysis.show_analysis(an, lines)
        if an is not None:
            self.scene.mark_unreachable(set(an.unreachable))

    def show_frame(self, live: LiveRun, view: ViewState, trails: bool) -> None:
        """The robots, the edges and (trails=True) the trails now; the camera if it follows the leader."""
        sim = live.sim
        if sim.scenario.M != len(self.scene.robots):
            return
        poses, leader, upto = sim.poses, sim.leader, None
        if view.scrub_t is not None:              # the run as it was then
            upto, _ = live.at(view.scrub_t)
            poses, leader = sim.history("poses")[upto], sim.history("leader")[upto]
        with self.client.atomic():
            self.scene.show_state(poses, leader, move_slots=view.follow or not any(
                w == "slot" for w, _ in view.held))
            self.scene.show_edges(sim.scenario.A, sim.scenario.B, poses, leader, view.show["edges"])
            self.network.show(self.scene.edges, sim.network if upto is None else None, poses, leader,
                              view.selected, view.show["edges"])
            if view.follow and view.follow_offsets is not None:
                # absolute pose every frame: relative updates would be lost to the client's camera echoes
                look_off, cam_off = view.follow_offsets
                look = np.r_[np.asarray(leader[:2], float), 0.0] + look_off     # the leader shown (scrubbed)
                self._camera(look + cam_off, look)
            if trails:
                self.scene.trails.show(live.trail_window(upto) if view.show["trails"] else None, live)
            marks = live.contacts_until(None if upto is None else float(sim.history("t")[upto]))
            if (len(marks), id(live.contacts)) != self._marks:
                self._marks = (len(marks), id(live.contacts))
                self.scene.show_contacts(np.array([c.xy for c in marks]).reshape(-1, 2), np.array([c.t for c in marks]))
            self.scene.show_slack(slack_at(sim, upto))
            self.scene.declutter(self.timeline.labels)

    def show_plots(self, live: LiveRun, ghost: Result | None, predicted: Result | None = None,
                   cursor: float | None = None) -> None:
        """Every plot from the live run's whole record (each plot thins it), the kept run's and the current
        design's predicted run (compared with the kept one), and a line at cursor (s; None: none)."""
        d = live.plot_data(HISTORY_CAP + 1, compared(ghost), compared(predicted))
        self.panels.plots.show(d, live.scenario, cursor)
        if self.panels.wide.on:
            self.panels.wide.plots.show(d, live.scenario, cursor)

    def show_ghost(self, ghost: Result | None) -> None:
        self.scene.show_ghost(None if ghost is None else prediction_paths(ghost))

    def show_status(self, live: LiveRun, state: str, speed: str | None, message: str,
                    scrub_t: float | None = None, details: bool = True) -> None:
        """The status line (with a warning when a QP was not solved this step, and what the time slider
        shows) and (details) the time slider and 'this run so far'."""
        sim, sc = live.sim, live.scenario
        if details:                    # the status line says the time too: the slider follows once a second
            self.panels.run.show_time(sim.t, sc.duration, sc.T, scrub_t)
        if not state.startswith("running"):
            self.panels.timeline.show_now(sim.t if scrub_t is None else scrub_t)
        if scrub_t is not None:
            k, t = live.at(scrub_t)
            err = float(metrics.largest_error(sim.history("e1")[k], sim.history("e2")[k]))
            message = (f"Showing t = {t:.1f} s: largest consensus error {err:.3g}, shape error "
                       f"{float(sim.history('shape')[k]):.3g} m (Play or the slider's end returns to now). "
                       + message)
        if live.contacts:
            first = live.contacts[0]
            more = len(live.contacts) - 1
            message = (message + " " if message else "") + (f"CONTACT: {first.words} at {first.t:.1f} s"
                                                             + (f" ({more} more since)" if more else "") + ".")
        if live.cut_off_now:           # core.cutoff: named, as in the summary
            cut = sim.cut_off_status()
            if cut is not None:
                message = (message + " " if message else "") + cut["text"] + "."
        dev, last = live.deviations()
        if last[3]:
            message = (message + " " if message else "") + "QPs NOT SOLVED this step: inputs from unconverged iterates"
        self.panels.run.show_status(sim.t, sc.duration, state, speed,
                                    spanning_text(sc.A, sc.B) + network_status(sim.network), message)
        if details:
            self.panels.analysis.show_run(sim.t, sim.k, sc.steps, live.shape_now(), live.consensus_now,
                                          live.settling_time(), dev, last, [(c.t, c.words) for c in live.contacts])

    def show_prediction(self, res: Result | None, visible: bool, partial: bool = False) -> None:
        """Draw a new predicted run (res; partial: its first part, the rest is being computed), or only show /
        hide the one drawn (res None)."""
        with self.client.atomic():
            self.scene.show_prediction(None if res is None else prediction_paths(res), visible)
        if res is not None:
            self.panels.analysis.show_prediction(res, partial)

    # ------------------------------------------------------------------ camera

    def _camera(self, position: np.ndarray, look_at: np.ndarray) -> None:
        cam = self.client.camera
        cam.position = np.asarray(position, float)       # (moves look_at along)
        cam.look_at = np.asarray(look_at, float)

    def fit_camera(self, p: Preset, kind: str, live: LiveRun, predicted: Result | None) -> camera.CameraFit:
        """Put the camera straight above the whole run ('run'), the formation or the leader ('follow')."""
        cam = self.client.camera
        wh = (1280.0, 800.0)
        if cam.image_width and cam.image_height:
            wh = (float(cam.image_width), float(cam.image_height))
        pred = None if predicted is None else predicted.poses[:, :, :2].reshape(-1, 2)
        sim = live.sim
        fit = camera.fit(p, kind, sim.leader[:2], sim.poses[:, :2], pred, self.scene.size, wh)
        cam.up_direction = (0.0, 0.0, 1.0)
        cam.fov = fit.fov
        self._camera(fit.position, fit.look_at)
        if fit.grid is not None:
            g = self.grid = fit.grid
            self.scene.show_grid(g.center, g.width, g.cell, g.section)
        self.fit = fit
        self.scene.m_px = 2.0 * fit.height * float(np.tan(fit.fov / 2)) / wh[1]
        sc = sim.scenario
        self._scale_at = self._scale_world = None
        L = np.asarray(sim.leader[:2], float)
        pts = np.vstack([np.asarray(sim.poses[:, :2], float), L + sc.offsets, L[None]])
        if kind == "follow":           # the bar stays where the screen has room for it (camera.scale_spot)
            self._scale_at = camera.scale_spot(fit, wh, L, pts, self._scale_length(sc))
        else:                          # the camera stays put: so does the bar, clear of the run's path
            self._scale_world = camera.scale_spot(fit, wh, np.zeros(2), run_points(p, pts, predicted),
                                                  self._scale_length(sc))
        self._show_scale(sc)
        return fit

    @staticmethod
    def _scale_length(sc: Scenario) -> float:
        return camera.nice(max(float(np.abs(sc.offsets).max(initial=0.0)), 0.05))

    def _show_scale(self, sc: Scenario) -> None:
        """The scale bar: 3 body sizes under the slots, or where fit_camera found room for it: by the leader (follow
        view) or in the world, clear of the run's path (a camera that stays put)."""
        reach = float(np.abs(sc.offsets).max(initial=0.0))
        self.scene.show_scale(self._scale_length(sc), reach + 3 * self.scene.size, self._scale_at, self._scale_world)


def run_points(p: Preset, now: np.ndarray, predicted: Result | None) -> np.ndarray:
    """What the scale bar of a camera that stays put keeps clear of, (n, 2) m: the robots and slots now (now
    (k, 2) m), the start poses, the leader's planned path, the obstacles and the predicted run's paths."""
    pts = [now, np.array([f.pose[:2] for f in p.followers], float).reshape(-1, 2), camera.leader_path(p),
           camera.obstacle_extent(p)]
    if predicted is not None:
        pts += [predicted.poses[:, :, :2].reshape(-1, 2), predicted.leader[:, :2]]
    return np.vstack(pts)
