"""The Timeline tab: the run's changes in time order, a strip of the leader's twist with a mark at each
change and at now, the chosen change's editor, changes added at the current time from the design, the
leader's path templates and its schedule as a table (docs/SCENARIO.md)."""
from __future__ import annotations

from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

from core import Preset, Scenario
from core.timeline import at_step

from .. import intents as it
from .. import timeline_edits as tl
from ..design_edits import TEMPLATES
from .design import robot_options
from .wiring import Wiring, set_if_changed

MAX_ROWS = 12            # schedule rows shown as editable boxes (the rest: edit the preset's JSON)
MAX_LINKS = 400          # links the 'Link' chooser lists (a complete graph of 60 has 3540; the Graph tab has all)
NONE = "(no changes yet)"
# the change times as vertical lines (timeline_edits.vertical_lines), on a scale of their own
CHANGE_SCALE = {"changes": uplot.Scale(auto=False, range=(0.0, 1.0))}
EVENT_SERIES = uplot.Series(label="changes", stroke="rgb(110,110,110)", width=1.5, dash=(4.0, 3.0),
                            scale="changes", points={"show": False})
NOW_SERIES = uplot.Series(label="now", stroke="rgb(220,20,30)", width=1.5, scale="changes", points={"show": False})


def entry_options(es: list[tl.Entry]) -> tuple[str, ...]:
    """The chooser's options: '1 · t = 20 s · new formation (4 slots)', ... ('(no changes yet)' without)."""
    return tuple(f"{k + 1} · {tl.label(e)}" for k, e in enumerate(es)) or (NONE,)


def listing(es: list[tl.Entry], duration: float, now: float) -> str:
    """The changes as a numbered list in time order, with where the run is now (s)."""
    head = f"**The run's changes** (0 to {duration:g} s; now t = {now:.1f} s)"
    if not es:
        return head + ": none. Add one at the current time below, or give the leader a path."
    lines, marked = [], False
    for k, e in enumerate(es):
        if not marked and e.t > now + 1e-9:
            lines.append(f"- ▶ *now, t = {now:.1f} s*")
            marked = True
        lines.append(f"{k + 1}. **{e.t:g} s** · {e.text}")
    if not marked:
        lines.append(f"- ▶ *now, t = {now:.1f} s*")
    return head + ":\n\n" + "\n".join(lines)


def twist_strip(p: Preset, now: float) -> tuple[np.ndarray, ...]:
    """The strip's columns: t (s), the leader's v (m/s) and omega (rad/s) as steps over the run, a
    vertical line at every change and one at now."""
    D = float(p.duration)
    rows = [(0.0, float(p.leader.v), float(p.leader.omega))]
    rows += [(float(e.t), float(e.v), float(e.omega)) for e in p.leader.schedule or [] if e.t < D]
    t, v, w = [], [], []
    for n, (t0, v0, w0) in enumerate(rows):
        t1 = rows[n + 1][0] if n + 1 < len(rows) else D
        t += [t0, t1]
        v += [v0, v0]
        w += [w0, w0]
    x, ys = np.array(t), [np.array(v), np.array(w)]
    x, ys = tl.vertical_lines(x, ys, sorted({e.t for e in tl.entries(p) if e.t < D}))
    x, ys = tl.vertical_lines(x, ys, [min(max(now, 0.0), D)])
    return (x, *ys)


class TimelinePanel:
    """Handles: listing (markdown), strip (uPlot), event (dropdown), when (number, s), twist (vector2 v, omega),
    weight (number), robot (dropdown), use_slots, delete (buttons); pattern (dropdown), spacing (number),
    here_pattern, link (dropdown), here_link, fail_robot (dropdown), here_fail (buttons); path (dropdown),
    path_v, path_turn (numbers), apply_path (button); rows (vector3 per schedule row), row_buttons.
    links: the links the 'Link' chooser lists, (sender (None: the leader), receiver) 0-based."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring, M: int):
        self.gui, self.wiring = gui, wiring
        self.listing = gui.add_markdown("")
        self.strip = gui.add_uplot(
            (np.array([0.0, 1.0]), *(np.full(2, np.nan) for _ in range(4))),
            (uplot.Series(label="t (s)"), uplot.Series(label="v_L (m/s)", stroke="rgb(31,119,180)", width=2),
             uplot.Series(label="ω_L (rad/s)", stroke="rgb(255,127,14)", width=2), EVENT_SERIES, NOW_SERIES),
            title="The leader's twist over the run, the changes and now", aspect=2.4,
            scales={"x": uplot.Scale(time=False, auto=True), **CHANGE_SCALE})
        self._chosen_change(gui, wiring, M)
        self._add_here(gui, wiring, M)
        self._leader_path(gui, wiring)
        self._p: Preset | None = None
        self._sc: Scenario | None = None
        self._now = 0.0
        self._shown: tuple | None = None          # what the listing and the strip show
        self._links_key: tuple | None = None      # what the link chooser was made from
        self._twist: tuple[float, float] | None = None

    def _chosen_change(self, gui: viser.GuiApi, wiring: Wiring, M: int) -> None:
        """The folder that edits or deletes the change picked in the listing."""
        with gui.add_folder("The chosen change", expand_by_default=True):
            self.event = gui.add_dropdown("Change", (NONE,), hint="Pick a change to edit or delete it")
            wiring.on_update(self.event, lambda ev: None if ev.target.value == NONE
                             else it.SelectEvent(self.event.options.index(ev.target.value)))
            self.when = gui.add_number("At t (s)", 0.0, step=0.1, hint="When the change happens (rounded to the "
                                       "sampling grid; before the end of the run)")
            wiring.on_update(self.when, lambda ev: it.EditEvent(t=float(ev.target.value)))
            self.twist = gui.add_vector2("Leader v, ω", (0.0, 0.0), step=0.01, visible=False,
                                         hint="From this time on the leader drives v (m/s), ω (rad/s)")
            wiring.on_update(self.twist, lambda ev: it.EditEvent(v=float(ev.target.value[0]),
                                                                 omega=float(ev.target.value[1])))
            self.weight = gui.add_number("Weight", 0.0, step=0.1, visible=False,
                                         hint="The new a_ij or b_i from this time on (0 removes the link)")
            wiring.on_update(self.weight, lambda ev: it.EditEvent(weight=float(ev.target.value)))
            self.robot = gui.add_dropdown("Its robot", robot_options(M)[1:], visible=False)
            wiring.on_update(self.robot, lambda ev: it.EditEvent(robot=self.robot.options.index(ev.target.value)))
            self.use_slots = gui.add_button("Take the design's current slots", visible=False)
            wiring.on_click(self.use_slots, lambda ev: it.EditEvent(slots=True))
            self.delete = gui.add_button("Delete this change", icon=viser.Icon.TRASH, color="red", disabled=True)
            wiring.on_click(self.delete, lambda ev: it.RemoveEvent())

    def _add_here(self, gui: viser.GuiApi, wiring: Wiring, M: int) -> None:
        """The folder that adds a pattern switch, a dropped link or a failure at the current time."""
        with gui.add_folder("Add at the current time", expand_by_default=True):
            self.pattern = gui.add_dropdown("New pattern", (tl.CURRENT_SLOTS, *TEMPLATES),
                                            initial_value=tl.CURRENT_SLOTS,
                                            hint="The slots from now on: the design's as they are, or a shape")
            self.spacing = gui.add_number("Pattern spacing (m)", 0.3, min=0.05, max=10.0, step=0.05)
            self.here_pattern = gui.add_button("Switch to this pattern here")
            wiring.on_click(self.here_pattern, lambda ev: it.AddEventHere(
                "formation", pattern=self.pattern.value, spacing=float(self.spacing.value)))
            self.links: list[tuple[int | None, int]] = []
            self.link = gui.add_dropdown("Link", ("(no links)",), hint="A link in force now, sender → receiver")
            self.here_link = gui.add_button("Drop this link here", disabled=True)
            wiring.on_click(self.here_link, lambda ev: self.link_intent())
            self.fail_robot = gui.add_dropdown("Robot to fail", robot_options(M)[1:])
            self.here_fail = gui.add_button("Fail this robot here")
            wiring.on_click(self.here_fail, lambda ev: it.AddEventHere(
                "fail", robot=self.fail_robot.options.index(self.fail_robot.value)))

    def _leader_path(self, gui: viser.GuiApi, wiring: Wiring) -> None:
        """The folder of the leader's path templates and its schedule rows."""
        with gui.add_folder("Leader path", expand_by_default=True):
            self.path = gui.add_dropdown("Path", tl.PATH_TEMPLATES, initial_value="Figure-8",
                                         hint="Circle; Figure-8: one circle left, one right; S-curve: half left, "
                                              "half right, then straight; Straight then turn: a third straight")
            self.path_v = gui.add_number("Path speed v (m/s)", 0.4, step=0.05)
            self.path_turn = gui.add_number("Path turn rate |ω| (rad/s)", 0.2, min=0.0, step=0.01)
            self.apply_path = gui.add_button("Apply to the leader")
            wiring.on_click(self.apply_path, lambda ev: it.ApplyLeaderPath(
                self.path.value, float(self.path_v.value), float(self.path_turn.value)))
            self.rows_note = gui.add_markdown("")
            self.rows_folder = gui.add_folder("Schedule: rows t (s), v (m/s), ω (rad/s)", expand_by_default=True)
            self.rows: list[viser.GuiVector3Handle] = []
            self.row_buttons = gui.add_button_group("Rows", ("Add row", "Remove last row"),
                                                    hint="A row at the current time (with the twist in force "
                                                         "there), or the last row removed")
            wiring.on_click(self.row_buttons, lambda ev: it.AddScheduleRow() if ev.target.value == "Add row"
                            else it.RemoveScheduleRow())

    def link_intent(self) -> it.Intent | None:
        """'Drop this link here' for the link chosen (None: there is none)."""
        if self.link.value not in self.link.options or not self.links:
            return None
        j, i = self.links[self.link.options.index(self.link.value)]
        return it.AddEventHere("link", sender=-1 if j is None else j, receiver=i)

    def _rebuild_rows(self, n: int) -> None:
        for h in self.rows:
            h.remove()
        self.rows = []
        with self.rows_folder:
            for k in range(min(n, MAX_ROWS)):
                h = self.gui.add_vector3(f"Row {k + 1}", (0.0, 0.0, 0.0), step=0.01)
                self.wiring.on_update(h, self._row_setter(k))
                self.rows.append(h)

    def _row_setter(self, k: int) -> Any:
        return lambda ev: it.EditScheduleRow(k, (float(ev.target.value[0]), float(ev.target.value[1]),
                                                 float(ev.target.value[2])))

    def show(self, p: Preset, sc: Scenario, selected: int) -> None:
        """The listing, the strip, the chooser and editor (selected: the entry chosen), the robots, the
        schedule rows and the path template's defaults, from the design p (sc its Scenario)."""
        self._p, self._sc = p, sc
        es = tl.entries(p)
        opts = entry_options(es)
        set_if_changed(self.event, "options", opts)
        set_if_changed(self.event, "value", opts[min(selected, len(opts) - 1)])
        e = es[selected] if 0 <= selected < len(es) else None
        set_if_changed(self.delete, "disabled", e is None)
        set_if_changed(self.when, "disabled", e is None)
        if e is not None:
            set_if_changed(self.when, "value", round(e.t, 6))
        kind = None if e is None else e.kind
        set_if_changed(self.twist, "visible", kind == "leader")
        set_if_changed(self.weight, "visible", kind in ("edge", "pin"))
        set_if_changed(self.robot, "visible", kind in ("pin", "fail"))
        set_if_changed(self.use_slots, "visible", kind == "formation")
        robots = robot_options(len(p.followers))[1:]
        for h in (self.robot, self.fail_robot):
            set_if_changed(h, "options", robots)
            if h.value not in robots:
                set_if_changed(h, "value", robots[0])
        if e is not None and e.source == "schedule":
            row = (p.leader.schedule or [])[e.n]
            set_if_changed(self.twist, "value", (round(row.v, 6), round(row.omega, 6)))
        elif e is not None:
            ev = (p.events or [])[e.n]
            if ev.weight is not None:
                set_if_changed(self.weight, "value", round(float(ev.weight), 6))
            who = ev.pin if ev.pin is not None else ev.fail
            if who is not None:
                set_if_changed(self.robot, "value", robots[int(who) - 1])
        sched = p.leader.schedule or []
        if len(self.rows) != min(len(sched), MAX_ROWS):
            self._rebuild_rows(len(sched))
        for box, r in zip(self.rows, sched, strict=False):
            set_if_changed(box, "value", (round(r.t, 6), round(r.v, 6), round(r.omega, 6)))
        more = len(sched) - len(self.rows)
        set_if_changed(self.rows_note, "content", (f"From t = 0 the leader drives v = {p.leader.v:g} m/s, "
                                                   f"ω = {p.leader.omega:g} rad/s" + (", then by the rows below."
                                                   if sched else "; add rows to change its twist later.")
                                                   + (f" ({more} more rows: edit the preset's JSON.)" if more > 0
                                                      else "")))
        twist = (float(p.leader.v), abs(float(p.leader.omega)))
        if twist != self._twist:            # the template starts from the leader's own speed and turn rate
            self._twist = twist
            set_if_changed(self.path_v, "value", round(twist[0], 6))
            if twist[1] > 0:
                set_if_changed(self.path_turn, "value", round(twist[1], 6))
        self.show_now(self._now)

    def show_now(self, now: float) -> None:
        """Where the run is (s): the listing's marker, the strip's line and the links in force now (each
        redrawn only when what it shows changed: show runs on every drag update)."""
        p, sc = self._p, self._sc
        if p is None or sc is None:
            return
        self._now = now
        es = tl.entries(p)
        labels = tuple(tl.label(e) for e in es)
        key = (now, labels, p.leader.v, p.leader.omega, p.duration)
        if key != self._shown:
            self._shown = key
            set_if_changed(self.listing, "content", listing(es, float(p.duration), now))
            self.strip.data = twist_strip(p, now)
        k = int(round(now / sc.T))
        lkey = (k, sc.A.tobytes(), sc.B.tobytes(), labels)
        if lkey != self._links_key:
            self._links_key = lkey
            phase = at_step(sc, min(k, max(sc.steps - 1, 0)))
            self.links = tl.links_at(phase.A, phase.B)[:MAX_LINKS]
            opts = tuple(tl.link_label(x) for x in self.links) or ("(no links)",)
            set_if_changed(self.link, "options", opts)
            if self.link.value not in opts:
                set_if_changed(self.link, "value", opts[0])
            set_if_changed(self.here_link, "disabled", not self.links)
