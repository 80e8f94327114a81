"""The session's handlers for intents that change the design or the view (the worker calls them).

A design change goes one way: edit -> validated Preset -> Scenario -> the live run takes it
(``core.simulate.reset_reason`` says whether it can, live) -> the views are refreshed -> the predicted run
is requested.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from core import Preset, PresetError, Scenario
from core.analysis import analyze
from core.limits import GUI_MAX_FOLLOWERS
from core.simulate import reset_reason

from .. import outputs
from . import design_edits as de
from . import intents as it
from .editing import edit_for
from .live import HISTORY_CAP
from .text import safe_filename

if TYPE_CHECKING:
    from .session import Session

PRED_DRAG_INTERVAL = 0.2  # s between predictions while a gizmo is dragged


class DesignHandlers:
    """Mixed into Session: design edits, drags, presets in and out, and the view intents."""

    def design_handlers(self: Session) -> dict[type, Callable[[Any], None]]:
        edits = (it.SetParam, it.EditSlot, it.EditStart, it.EditHeading, it.ToggleEdge, it.TogglePin,
                 it.SetTopology)
        return {**dict.fromkeys(edits, self._edit), it.AddFollower: self._add_follower,
                it.RemoveSelected: self._remove_selected,
                it.SlotDrag: self._slot_drag, it.StartDrag: self._start_drag, it.LoadBundled: self._load_bundled,
                it.Upload: self._upload, it.SavePreset: self._save, it.DownloadCsv: self._download_csv,
                it.SetDragMode: self._drag_mode, it.ToggleShow: self._toggle_show, it.SetView: self._set_view,
                it.Select: self._select, it.ChooseAdjRow: self._adj_row}

    # ------------------------------------------------------------------ refreshing

    def show_design(self: Session) -> None:
        """Every panel and the design's part of the scene, from the current design."""
        self.view.clamp(len(self.preset.followers))
        self.views.show_design(self.preset, self.scenario, self.view, self.player.playing,
                               self.live.sim.k == 0, self.typing.pending)
        self._dirty.add("status")

    def _show_analysis(self: Session) -> None:
        try:
            an = analyze(self.scenario)
            self.views.show_analysis(an, an.sentences(self.scenario.scheme))
        except Exception as e:   # the analysis must never break editing
            self.views.show_analysis(None, [f"Analysis failed: {e}"])

    # ------------------------------------------------------------------ edits

    def _edit(self: Session, intent: it.Intent, drag: bool = False) -> bool:
        """Apply the edit an intent asks for; on a problem say so and keep the design."""
        e = edit_for(intent, self.view.selected)
        if e is None:
            return False
        try:
            new = e.apply(self.preset)
        except (PresetError, ValueError, TypeError) as err:
            lines = err.errors if isinstance(err, PresetError) else [str(err)]
            self.notify(f"Refused: {e.title}", "The design is unchanged.\n" + "\n".join(lines), color="red")
            self.show_design()                 # the widget shows the design's value again
            return False
        self.set_design(new, drag=drag)
        return True

    def _remove_selected(self: Session, intent: it.RemoveSelected) -> None:
        if self.view.selected < 0:
            self.notify("Nothing removed", "Select a follower (R1, R2, ...) in 'Robot' first; the leader cannot be "
                        "removed.", color="orange")
        else:
            self._edit(intent)

    def _add_follower(self: Session, intent: it.AddFollower) -> None:
        if len(self.preset.followers) >= GUI_MAX_FOLLOWERS:
            self.notify("Refused: add follower", f"followers: the browser designer allows at most "
                        f"{GUI_MAX_FOLLOWERS} followers", color="red")
        elif self._edit(intent):
            self.view.selected = len(self.preset.followers) - 1
            self.show_design()

    def set_design(self: Session, new: Preset, loaded: bool = False, drag: bool = False) -> None:
        """Make new the design; the run takes it live where it can, else it restarts at t = 0."""
        old = self.preset
        self.preset, self.scenario = new, Scenario.from_preset(new)
        why = reset_reason(self.live.scenario, self.scenario)
        if loaded or why is not None or self.live.sim.k == 0:
            if self.live.sim.k > 0 and not loaded:
                self.notify("Run reset to t = 0", f"{why}; press Play to run the new design.", color="blue",
                            seconds=5)
            if loaded or why is not None:
                self.player.stop()
            self.new_run()
        else:
            self.live.reconfigure(self.scenario)
        if loaded or len(old.followers) != len(new.followers):
            self.view.clamp(len(new.followers))
            self.views.rebuild(new, self.view)
        self.show_design()
        self._show_analysis()
        self._dirty.add("scene")
        if loaded:
            self.pred_result = None
            self.views.fit_camera(new, "run", self.live, None)
        if not drag:
            self.request_prediction()

    # ------------------------------------------------------------------ drags

    def _on_drag(self: Session, which: str, robot: int | None, phase: str, xy: tuple[float, float],
                 t: float) -> None:
        """The scene's gizmo callback (viser's thread): post the drag."""
        if which == "slot" and robot is not None:
            self.post(it.SlotDrag(robot, phase, xy, t))  # type: ignore[arg-type]
        else:
            self.post(it.StartDrag(robot, phase, xy, t))  # type: ignore[arg-type]

    def _drag(self: Session, key: tuple[str, int | None], i: it.SlotDrag | it.StartDrag, now_xy: Any) -> None:
        # The client keeps the grabbed point under the mouse in the world and reports it relative to the
        # gizmo's parent; redrawing a held gizmo (or moving /slots under a held slot in a fixed view) would
        # fight the mouse: measured, a 0.36 m slot drag landed 1.1 m away. So held gizmos are left alone.
        if i.phase == "start":
            self.view.held.add(key)
            return
        if i.phase == "end":
            self.view.held.discard(key)
        if np.abs(np.asarray(now_xy[:2], float) - i.xy).max() > 1e-12 and not self._edit(i, drag=True):
            return
        if i.phase == "end":
            self._drag_end = (self.request_prediction(), i.t_event)
        elif time.perf_counter() - self._last_pred >= PRED_DRAG_INTERVAL:
            self.request_prediction()

    def _slot_drag(self: Session, i: it.SlotDrag) -> None:
        self.drag_events.append((i.phase, i.robot))
        if i.robot < len(self.preset.followers):
            self._drag(("slot", i.robot), i, self.preset.followers[i.robot].offset)

    def _start_drag(self: Session, i: it.StartDrag) -> None:
        if i.robot is None or i.robot < len(self.preset.followers):
            node = self.preset.leader if i.robot is None else self.preset.followers[i.robot]
            self._drag(("start", i.robot), i, node.pose)

    # ------------------------------------------------------------------ presets in and out

    def _load_bundled(self: Session, i: it.LoadBundled) -> None:
        match = [path for label, path in de.bundled_presets() if label == i.label]   # only files found ourselves
        if not match:
            self.notify("Refused: bundled preset", "Unknown preset.", color="red")
            return
        try:
            p = de.validate(match[0].read_bytes())
        except (OSError, PresetError) as e:
            self.notify("Could not load the preset", "\n".join(e.errors if isinstance(e, PresetError) else [str(e)]),
                        color="red")
            return
        self.set_design(p, loaded=True)
        self.notify("Preset loaded", p.name, color="green", seconds=4)

    def _upload(self: Session, i: it.Upload) -> None:
        try:
            p = de.parse_upload(i.content)
        except PresetError as e:
            self.notify(f"Refused: {i.name}", "The file was not loaded; the design is unchanged.\n"
                        + "\n".join(e.errors[:12]) + ("\n…" if len(e.errors) > 12 else ""), color="red", seconds=None)
            return
        self.set_design(p, loaded=True)
        self.notify("Preset loaded", f"{i.name}: {p.name}", color="green", seconds=4)

    def _save(self: Session, _: it.SavePreset) -> None:
        self.client.send_file_download(safe_filename(self.preset.name), self.preset.to_json().encode("utf-8"),
                                       save_immediately=True)

    def _download_csv(self: Session, _: it.DownloadCsv) -> None:
        res = self.live.sim.result()
        if res.steps == 0:
            self.notify("Nothing to download yet", "Press Play or Step first: the file holds the run so far.",
                        color="blue", seconds=5)
            return
        self.client.send_file_download(safe_filename(self.preset.name, "-run.csv"),
                                       outputs.trajectory_csv(res).encode("utf-8"), save_immediately=True)
        if res.t[0] > 0:      # the session keeps the last HISTORY_CAP periods of an endless run
            self.notify("Run downloaded (the last part)", f"t = {res.t[0]:.1f} to {res.t[-1]:.1f} s: the designer "
                        f"keeps the last {HISTORY_CAP} periods; the command line's `run` writes whole runs.",
                        color="blue", seconds=8)

    # ------------------------------------------------------------------ the view

    def _drag_mode(self: Session, i: it.SetDragMode) -> None:
        if i.mode in ("Slots", "Start poses", "Off"):
            self.view.drag_mode = i.mode
            self.show_design()

    def _toggle_show(self: Session, i: it.ToggleShow) -> None:
        if i.what in self.view.show:
            self.view.show[i.what] = not self.view.show[i.what]
            self.show_design()
            self._dirty.add("scene")
            if i.what == "prediction":
                self.views.show_prediction(None, self.view.show["prediction"])

    def _set_view(self: Session, i: it.SetView) -> None:
        self.view.follow = i.kind == "follow"
        fit = self.views.fit_camera(self.preset, i.kind, self.live, self.pred_result)
        leader = np.r_[np.asarray(self.live.sim.leader[:2], float), 0.0]
        self.view.follow_offsets = (fit.look_at - leader, fit.position - fit.look_at)

    def _select(self: Session, i: it.Select) -> None:
        if -1 <= i.robot < len(self.preset.followers):
            self.view.selected = i.robot
            self.show_design()

    def _adj_row(self: Session, i: it.ChooseAdjRow) -> None:
        if self.views.panels.graph.row_chooser is not None and 0 <= i.receiver < len(self.preset.followers):
            self.view.adj_row = i.receiver
            self.show_design()
