"""The session's handlers of the intents that change the design or the view (the worker calls them).

A design change goes one way: edit -> validated Preset -> Scenario -> the live run takes it
(``core.simulate.reset_reason`` says whether it can, live) -> the views are refreshed -> the predicted run
is requested.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from core import Preset, PresetError, Scenario
from core.analysis import analyze, loop_known, remember
from core.limits import GUI_MAX_FOLLOWERS
from core.simulate import reset_reason

from ..outputs import files as outputs
from . import design_edits as de
from . import intents as it
from . import timeline_edits as tl
from .editing import Edit, edit_for
from .live import HISTORY_CAP
from .text import robot_name, safe_filename

if TYPE_CHECKING:
    from .session import Session

PRED_DRAG_INTERVAL = 0.2  # s between predictions while a gizmo is dragged


def handlers(s: Session) -> dict[type, Callable[[Any], Any]]:
    """The handler of each design and view intent, bound to the session."""
    table: dict[type, Callable[..., Any]] = {
        it.AddFollower: _add_follower, it.RemoveSelected: _remove_selected, it.SlotDrag: _slot_drag,
        it.StartDrag: _start_drag, it.LoadBundled: _load_bundled, it.Upload: _upload, it.SavePreset: _save,
        it.DownloadCsv: _download_csv, it.SetDragMode: _drag_mode, it.ToggleShow: _toggle_show,
        it.SetView: set_view, it.Select: _select, it.ChooseAdjRow: _adj_row, it.Undo: _undo_redo, it.Redo: _undo_redo,
        it.SetPresentation: _presentation, it.SetLogScale: _log_scale, it.ApplyTemplate: _template,
        it.SetWidePlots: _wide_plots,
        it.ClickRobot: _click_robot, it.Scrub: _scrub, it.KeepGhost: _keep_ghost, it.ClearGhost: _clear_ghost,
        it.ObstacleDrag: _obstacle_drag, it.SelectObstacle: _select_obstacle, it.AddObstacle: _add_obstacle,
        it.RemoveObstacle: _remove_obstacle, it.ShowAgain: lambda s, i: show_design(s),
        it.AnalysisReady: _analysis_ready,
        **dict.fromkeys((it.SetParam, it.EditSlot, it.EditStart, it.EditHeading, it.ToggleEdge, it.TogglePin,
                         it.SetTopology, it.EditObstacle, it.SetBodies), edit),
    }
    return {k: partial(fn, s) for k, fn in table.items()}


# ------------------------------------------------------------------ refreshing

def show_design(s: Session) -> None:
    """Every panel and the design's part of the scene, from the current design."""
    s.view.clamp(len(s.preset.followers), de.obstacle_count(s.preset))
    s.view.event = max(0, min(s.view.event, len(tl.entries(s.preset)) - 1))
    s.views.show_design(s.preset, s.scenario, s.view, s.player.playing, s.live.sim.k == 0, s.typing.pending,
                        s.undo.counts)
    s._dirty.add("status")


def show_analysis(s: Session) -> None:
    """The design analysis in words and the unreachable followers marked in the scene. A design whose heading
    loop is new is analysed in the prediction pool (if there is one) and shown when ready (AnalysisReady)."""
    s.analysis_gen += 1
    pool = s.predictor.pool
    if pool is not None and not loop_known(s.scenario):
        gen, sc = s.analysis_gen, s.scenario
        s.views.panels.analysis.show_analysis_computing()
        pool.analyze(sc, lambda an, err: s.post(it.AnalysisReady(gen, sc, an, err)))
        return
    try:
        an = analyze(s.scenario)
        s.views.show_analysis(an, an.sentences(s.scenario.scheme))
    except Exception as e:   # the analysis must never break editing
        s.views.show_analysis(None, [f"Analysis failed: {e}"])


def _analysis_ready(s: Session, i: it.AnalysisReady) -> None:
    if i.gen != s.analysis_gen:          # the design changed again since
        return
    if i.analysis is None:
        s.views.show_analysis(None, [f"Analysis failed: {i.error}"])
        return
    remember(i.scenario, i.analysis)
    s.views.show_analysis(i.analysis, i.analysis.sentences(i.scenario.scheme))


# ------------------------------------------------------------------ edits

def edit(s: Session, intent: it.Intent, drag: bool = False) -> bool:
    """Apply the edit an intent asks for; on a problem say so and keep the design."""
    e = edit_for(intent, s.view.selected, s.view.obstacle)
    if e is None:
        return False
    return apply_edit(s, e, drag)


def apply_edit(s: Session, e: Edit, drag: bool = False) -> bool:
    """Make the edit e (undoable); on a problem say so under its title and keep the design."""
    try:
        new = e.apply(s.preset)
    except (PresetError, ValueError, TypeError) as err:
        lines = err.errors if isinstance(err, PresetError) else [str(err)]
        s.notify(f"Refused: {e.title}", "The design is unchanged.\n" + "\n".join(lines), color="red")
        show_design(s)                 # the widget shows the design's value again
        return False
    if not drag:                       # a drag was saved for undo when it started
        s.undo.push(s.preset)
    set_design(s, new, drag=drag)
    return True


def _remove_selected(s: Session, intent: it.RemoveSelected) -> None:
    if s.view.selected < 0:
        s.notify("Nothing removed", "Select a follower (R1, R2, ...) in 'Robot' first; the leader cannot be "
                    "removed.", color="orange")
    else:
        edit(s, intent)


def _add_follower(s: Session, intent: it.AddFollower) -> None:
    if len(s.preset.followers) >= GUI_MAX_FOLLOWERS:
        s.notify("Refused: add follower", f"followers: the browser designer allows at most "
                    f"{GUI_MAX_FOLLOWERS} followers", color="red")
    elif edit(s, intent):
        s.view.selected = len(s.preset.followers) - 1
        show_design(s)


def set_design(s: Session, new: Preset, loaded: bool = False, drag: bool = False) -> None:
    """Make new the design; the run takes it live where it can, else it restarts at t = 0."""
    old = s.preset
    s.preset, s.scenario = new, Scenario.from_preset(new)
    why = reset_reason(s.live.scenario, s.scenario)
    if loaded or why is not None or s.live.sim.k == 0:
        if s.live.sim.k > 0 and not loaded:
            s.notify("Run reset to t = 0", f"{why}; press Play to run the new design.", color="blue",
                        seconds=5)
        if loaded or why is not None:
            s.player.stop()
        s.new_run()
    else:
        s.live.reconfigure(s.scenario)
        s.run_changed_live()
    if loaded or len(old.followers) != len(new.followers):
        s.view.clamp(len(new.followers))
        s.views.rebuild(new, s.scenario, s.view)
    show_design(s)
    show_analysis(s)
    s._dirty.add("scene")
    if loaded:
        s.pred_result = None
        set_view(s, it.SetView("follow" if s.view.follow else "run"))
    if not drag:
        s.request_prediction()


# ------------------------------------------------------------------ drags

def on_drag(s: Session, which: str, robot: int | None, phase: str, xy: tuple[float, float],
             t: float) -> None:
    """The scene's gizmo callback (viser's thread): post the drag."""
    if which == "slot" and robot is not None:
        s.post(it.SlotDrag(robot, phase, xy, t))  # type: ignore[arg-type]
    elif which == "obstacle" and robot is not None:
        s.post(it.ObstacleDrag(robot, phase, xy, t))  # type: ignore[arg-type]
    else:
        s.post(it.StartDrag(robot, phase, xy, t))  # type: ignore[arg-type]


def _drag(s: Session, key: tuple[str, int | None], i: it.SlotDrag | it.StartDrag | it.ObstacleDrag,
          now_xy: Any) -> None:
    # The client keeps the grabbed point under the mouse in the world and reports it relative to the
    # gizmo's parent; redrawing a held gizmo (or moving /slots under a held slot in a fixed view) would
    # fight the mouse: measured, a 0.36 m slot drag landed 1.1 m away. So held gizmos are left alone.
    if i.phase == "start":
        s.undo.push(s.preset)                                      # a whole drag is one undo step
        s.view.held.add(key)
        if isinstance(i, it.ObstacleDrag):                         # the Design tab shows what is dragged
            s.view.obstacle = i.index
        else:
            s.view.selected = -1 if i.robot is None else i.robot
        show_design(s)
        return
    if i.phase == "end":
        s.view.held.discard(key)
    if np.abs(np.asarray(now_xy[:2], float) - i.xy).max() > 1e-12 and not edit(s, i, drag=True):
        return
    if i.phase == "end":
        s._drag_end = (s.request_prediction(), i.t_event)
        s._redraw_wait.append((s.pred_gen_requested, i.t_event))
    elif time.perf_counter() - s._last_pred >= PRED_DRAG_INTERVAL:
        s._redraw_wait.append((s.request_prediction(), i.t_event))
    del s._redraw_wait[:-100]                                     # bounded, should predictions keep failing


def _slot_drag(s: Session, i: it.SlotDrag) -> None:
    s.drag_events.append((i.phase, i.robot))
    if i.robot < len(s.preset.followers):
        _drag(s, ("slot", i.robot), i, s.preset.followers[i.robot].offset)


def _obstacle_drag(s: Session, i: it.ObstacleDrag) -> None:
    if i.index < de.obstacle_count(s.preset):
        assert s.preset.safety is not None
        _drag(s, ("obstacle", i.index), i, s.preset.safety.obstacles[i.index].center)


def _select_obstacle(s: Session, i: it.SelectObstacle) -> None:
    if 0 <= i.index < de.obstacle_count(s.preset):
        s.view.obstacle = i.index
        show_design(s)


def _add_obstacle(s: Session, intent: it.AddObstacle) -> None:
    if edit(s, intent):
        s.view.obstacle = de.obstacle_count(s.preset) - 1
        if s.view.drag_mode != "Obstacles":
            s.view.drag_mode = "Obstacles"                         # so that it can be dragged at once
        show_design(s)


def _remove_obstacle(s: Session, intent: it.RemoveObstacle) -> None:
    if not de.obstacle_count(s.preset):
        s.notify("Nothing removed", "The design has no obstacles; 'Add obstacle' puts one near the leader.",
                 color="orange")
    else:
        edit(s, intent)


def _start_drag(s: Session, i: it.StartDrag) -> None:
    if i.robot is None or i.robot < len(s.preset.followers):
        node = s.preset.leader if i.robot is None else s.preset.followers[i.robot]
        _drag(s, ("start", i.robot), i, node.pose)


# ------------------------------------------------------------------ presets in and out

def _load_bundled(s: Session, i: it.LoadBundled) -> None:
    match = [path for label, path in de.bundled_presets() if label == i.label]   # only files found ourselves
    if not match:
        s.notify("Refused: bundled preset", "Unknown preset.", color="red")
        return
    try:
        p = de.validate(match[0].read_bytes())
    except (OSError, PresetError) as e:
        s.notify("Could not load the preset", "\n".join(e.errors if isinstance(e, PresetError) else [str(e)]),
                    color="red")
        return
    s.undo.push(s.preset)
    set_design(s, p, loaded=True)
    s.notify("Preset loaded", p.name, color="green", seconds=4)


def _upload(s: Session, i: it.Upload) -> None:
    try:
        p = de.parse_upload(i.content)
    except PresetError as e:
        s.notify(f"Refused: {i.name}", "The file was not loaded; the design is unchanged.\n"
                    + "\n".join(e.errors[:12]) + ("\n…" if len(e.errors) > 12 else ""), color="red", seconds=None)
        return
    s.undo.push(s.preset)
    set_design(s, p, loaded=True)
    s.notify("Preset loaded", f"{i.name}: {p.name}", color="green", seconds=4)


def _save(s: Session, _: it.SavePreset) -> None:
    s.client.send_file_download(safe_filename(s.preset.name), s.preset.to_json().encode("utf-8"),
                                   save_immediately=True)


def _download_csv(s: Session, _: it.DownloadCsv) -> None:
    res = s.live.sim.result()
    if res.steps == 0:
        s.notify("Nothing to download yet", "Press Play or Step first: the file holds the run so far.",
                    color="blue", seconds=5)
        return
    s.client.send_file_download(safe_filename(s.preset.name, "-run.csv"),
                                   outputs.trajectory_csv(res).encode("utf-8"), save_immediately=True)
    if res.t[0] > 0:      # the session keeps the last HISTORY_CAP periods of an endless run
        s.notify("Run downloaded (the last part)", f"t = {res.t[0]:.1f} to {res.t[-1]:.1f} s: the designer "
                    f"keeps the last {HISTORY_CAP} periods; the command line's `run` writes whole runs.",
                    color="blue", seconds=8)


# ------------------------------------------------------------------ the view

def _drag_mode(s: Session, i: it.SetDragMode) -> None:
    if i.mode in ("Slots", "Start poses", "Obstacles", "Off"):
        s.view.drag_mode = i.mode
        show_design(s)


def _toggle_show(s: Session, i: it.ToggleShow) -> None:
    if i.what in s.view.show:
        s.view.show[i.what] = not s.view.show[i.what]
        show_design(s)
        s._dirty.add("scene")
        if i.what == "prediction":
            s.views.show_prediction(None, s.view.show["prediction"])


def set_view(s: Session, i: it.SetView) -> None:
    s.view.follow = i.kind == "follow"
    fit = s.views.fit_camera(s.preset, i.kind, s.live, s.pred_result)
    leader = np.r_[np.asarray(s.live.sim.leader[:2], float), 0.0]
    s.view.follow_offsets = (fit.look_at - leader, fit.position - fit.look_at)


def _select(s: Session, i: it.Select) -> None:
    if -1 <= i.robot < len(s.preset.followers):
        s.view.selected = i.robot
        show_design(s)


def _adj_row(s: Session, i: it.ChooseAdjRow) -> None:
    if s.views.panels.graph.row_chooser is not None and 0 <= i.receiver < len(s.preset.followers):
        s.view.adj_row = i.receiver
        show_design(s)


# ------------------------------------------------------------------ undo, templates, clicks, the look

def _undo_redo(s: Session, i: it.Undo | it.Redo) -> None:
    undo = isinstance(i, it.Undo)
    p = s.undo.undo(s.preset) if undo else s.undo.redo(s.preset)
    if p is not None:
        set_design(s, p)
    elif undo:
        s.notify("Nothing to undo", "This is the design the session started with.", color="blue", seconds=3)
    else:
        s.notify("Nothing to redo", "No undone edit to redo.", color="blue", seconds=3)


def _template(s: Session, i: it.ApplyTemplate) -> None:
    try:
        new = de.set_pattern(s.preset, i.kind, i.spacing)
    except PresetError as e:
        s.notify(f"Refused: {i.kind} pattern", "The design is unchanged.\n" + "\n".join(e.errors), color="red")
        return
    s.undo.push(s.preset)
    set_design(s, new)


def _click_robot(s: Session, i: it.ClickRobot) -> None:
    """First click: the sender; second: the receiver, and the edge (or the leader's pin) is toggled."""
    first = s.view.edge_from
    if first == "none":
        if i.robot is None or i.robot < len(s.preset.followers):
            s.view.edge_from = i.robot
            show_design(s)
            s.notify("Edge from " + robot_name(i.robot), "Click the robot that should listen to it (click it again "
                     "to cancel).", color="blue", seconds=4)
        return
    s.view.edge_from = "none"
    show_design(s)
    if i.robot is None or i.robot == first or i.robot >= len(s.preset.followers):
        return                                   # cancelled, or the leader listens to nobody
    edit(s, it.TogglePin(i.robot) if first is None else it.ToggleEdge(receiver=i.robot, sender=first))


def _presentation(s: Session, i: it.SetPresentation) -> None:
    s.view.presentation = i.on
    s.views.set_presentation(i.on, s.preset)
    s.views.panels.plots.rebuild(len(s.preset.followers))     # the new plot size
    if i.on:
        set_view(s, it.SetView("follow"))                      # the formation large on the screen
    show_design(s)
    s._dirty |= {"scene", "plots"}


def _wide_plots(s: Session, i: it.SetWidePlots) -> None:
    s.view.wide_plots = i.on
    s.views.set_wide(i.on, s.view.presentation, len(s.preset.followers))
    s._dirty |= {"scene", "plots"}


def _log_scale(s: Session, i: it.SetLogScale) -> None:
    s.view.log_scale = i.on
    s.views.panels.plots.set_log(i.on, len(s.preset.followers))
    s.views.set_wide(s.view.wide_plots, s.view.presentation, len(s.preset.followers))
    s._dirty.add("plots")


def _scrub(s: Session, i: it.Scrub) -> None:
    """The time slider moved: show the run as it was then (pausing it), or, at the end, the run now."""
    sim = s.live.sim
    at_end = i.t >= sim.t - sim.scenario.T / 2
    if not at_end:
        s.player.stop()
    s.view.scrub_t = None if at_end else max(float(i.t), float(sim.history("t")[0]))
    s._dirty |= {"scene", "status", "plots"}       # the plots' line at the shown time


def _keep_ghost(s: Session, _: it.KeepGhost) -> None:
    if s.pred_result is None:
        s.notify("No predicted run yet", "Wait a moment for the predicted run of this design, then keep it.",
                 color="blue", seconds=4)
        return
    s.ghost = s.pred_result
    s.views.show_ghost(s.ghost)
    s.notify("Ghost kept", f"The predicted run of '{s.preset.name}' ({s.scenario.scheme}, R = {s.scenario.R:g}) is "
             "kept in grey: change the design to compare.", color="green", seconds=5)
    s._dirty.add("plots")


def _clear_ghost(s: Session, _: it.ClearGhost) -> None:
    s.ghost = None
    s.views.show_ghost(None)
    s._dirty.add("plots")
