"""Design intents turned into edits of the preset (no viser): a title for messages and a pure function.

Finding the edit never fails; applying one that cannot be made raises core.PresetError (or ValueError)
with what is wrong, and the session then keeps its design and says so under the edit's title.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from core import Preset, PresetError
from core.fields import field_spec

from . import design_edits as de
from . import intents as it
from . import timeline_edits as tl
from .parameters import parse, short_label
from .text import robot_name


@dataclass(frozen=True)
class Edit:
    """An edit of the design: its title in messages and the pure function that makes it."""
    title: str                        # names the edit in a refusal: 'Refused: <title>'
    apply: Callable[[Preset], Preset]


def _param(i: it.SetParam) -> Edit:
    title = short_label(i.path)
    if i.path in ("name", "description"):
        return Edit(title, lambda p: de.set_field(p, i.path, str(i.value)))
    if i.path == "safety.radius" and str(i.value).strip() == "":
        return Edit(title, lambda p: de.set_bodies(p, None))          # no radius: no bodies
    spec = field_spec(i.path)

    def apply(p: Preset) -> Preset:
        if i.path.startswith("safety.") and i.path != "safety.radius" and p.safety is None:
            raise PresetError([f"{i.path}: switch bodies on first (give a body radius)"])
        try:
            value = parse(spec, i.value)
        except ValueError as e:
            raise PresetError([f"{i.path}: {e}"]) from None
        return de.set_field(p, i.path, value)
    return Edit(title, apply)


def _near_leader(p: Preset) -> tuple[float, float]:
    """Where a new obstacle goes: 1 m ahead of the leader's start and 0.6 m to its left, off its path."""
    x, y, th = p.leader.pose
    return (round(x + math.cos(th) - 0.6 * math.sin(th), 3), round(y + math.sin(th) + 0.6 * math.cos(th), 3))


def _heading(degrees: float, robot: int | None) -> Edit:
    def apply(p: Preset) -> Preset:
        th = math.radians(float(degrees))
        if not math.isfinite(th):
            raise PresetError(["heading: not a finite number"])
        return de.set_start_heading(p, robot, th)
    return Edit("Start heading", apply)


def edit_for(intent: it.Intent, selected: int, obstacle: int = 0) -> Edit | None:
    """The edit an intent asks for (None: the intent edits nothing); selected: -1 the leader, else a
    follower, for the intents about the selected robot; obstacle: the selected obstacle (0-based)."""
    robot = None if selected < 0 else selected
    match intent:
        case it.SetParam():
            return _param(intent)
        case it.EditSlot(xy=xy) if selected >= 0:
            return Edit("Slot offset", lambda p: de.set_offset(p, selected, xy))
        case it.EditStart(xy=xy):
            return Edit("Start x, y", lambda p: de.set_start_xy(p, robot, xy))
        case it.EditHeading(degrees=deg):
            return _heading(deg, robot)
        case it.SlotDrag(robot=k, xy=xy):
            return Edit("Slot", lambda p: de.set_offset(p, k, xy))
        case it.StartDrag(robot=start, xy=xy):
            return Edit("Start pose", lambda p: de.set_start_xy(p, start, xy))
        case it.ToggleEdge(receiver=dst, sender=src):
            return Edit(f"Edge {robot_name(src)} → {robot_name(dst)}", lambda p: de.toggle_edge(p, dst, src))
        case it.TogglePin(follower=pinned):
            return Edit("Pinning B", lambda p: de.toggle_pin(p, pinned))
        case it.SetTopology(kind=kind):
            return Edit("Topology", lambda p: de.set_topology(p, kind))
        case it.AddFollower():
            return Edit("Add follower", de.add_follower)
        case it.SetBodies(on=on):
            return Edit("Bodies", lambda p: de.set_bodies(p, (p.safety.radius if p.safety else de.DEFAULT_BODY)
                                                         if on else None))
        case it.AddObstacle():
            return Edit("Add obstacle", lambda p: de.add_obstacle(p, _near_leader(p)))
        case it.RemoveObstacle():
            return Edit("Remove obstacle", lambda p: de.remove_obstacle(p, obstacle))
        case it.EditObstacle(xy=xy, radius=radius):
            return Edit("Obstacle", lambda p: de.set_obstacle(p, obstacle, xy, radius))
        case it.ObstacleDrag(index=k, xy=xy):
            return Edit("Obstacle", lambda p: de.set_obstacle(p, k, xy))
        case it.RemoveSelected() if selected >= 0:
            return Edit("Remove follower", lambda p: de.remove_follower(p, selected))
    return None


def _entry(p: Preset, index: int) -> tl.Entry:
    es = tl.entries(p)
    if not 0 <= index < len(es):
        raise PresetError([f"timeline: there is no entry {index + 1} (the run has {len(es)} changes)"])
    return es[index]


def _edit_entry(i: it.EditEvent, index: int) -> Callable[[Preset], Preset]:
    def apply(p: Preset) -> Preset:
        e = _entry(p, index)
        if i.slots:
            return tl.set_formation(p, e.n)
        return tl.edit_entry(p, e.source, e.n, t=i.t, v=i.v, omega=i.omega, weight=i.weight, robot=i.robot)
    return apply


def timeline_edit(intent: it.Intent, now: float, index: int) -> Edit | None:
    """The edit a Timeline-tab intent asks for (None: it edits nothing); now: the current time (s) for the
    changes added 'here'; index: the timeline entry selected (timeline_edits.entries)."""
    match intent:
        case it.AddEventHere(kind="formation", pattern=pattern, spacing=spacing):
            return Edit(f"Pattern at {now:g} s", lambda p: tl.formation_here(p, now, pattern, spacing))
        case it.AddEventHere(kind="link", sender=j, receiver=i):
            return Edit(f"Drop {tl.link_label((None if j < 0 else j, i))} at {now:g} s",
                        lambda p: tl.drop_link_here(p, now, None if j < 0 else j, i))
        case it.AddEventHere(kind="fail", robot=r):
            return Edit(f"Fail {robot_name(r)} at {now:g} s", lambda p: tl.fail_here(p, now, r))
        case it.EditEvent():
            return Edit("Timeline entry", _edit_entry(intent, index))
        case it.RemoveEvent():
            return Edit("Delete entry", lambda p: tl.remove_entry(p, (e := _entry(p, index)).source, e.n))
        case it.EditScheduleRow(n=n, row=(t, v, w)):
            return Edit(f"Schedule row {n + 1}", lambda p: tl.set_schedule_row(p, n, t, v, w))
        case it.AddScheduleRow():
            return Edit("Add schedule row", lambda p: tl.add_schedule_row(p, tl.next_row_time(p, now)))
        case it.RemoveScheduleRow(n=n):
            return Edit("Remove schedule row", lambda p: tl.remove_entry(
                p, "schedule", len(p.leader.schedule or []) - 1 if n < 0 else n))
        case it.ApplyLeaderPath(kind=kind, v=v, turn=turn):
            return Edit(f"{kind} leader path", lambda p: tl.set_leader_path(p, kind, v, turn))
    return None
