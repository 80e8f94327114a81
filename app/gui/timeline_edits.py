"""The run's timeline as pure edits of a preset (no viser): the leader's schedule and the events
(docs/SCENARIO.md), listed in time order, added at a time from the design, edited, removed; the leader's
path templates; vertical lines at the change times for the plots.

Every edit goes through ``design_edits.edit`` (core.parse_preset and the browser's limits) and raises
``core.PresetError`` with 'field: problem' lines; the caller then keeps its design. Times are checked to
lie in the run (0 <= t < duration) and rounded to the sampling grid k T, so the design says what happens.
Followers are 0-based in the arguments and 1-based in the preset and in every message.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core import Preset, PresetError

from . import design_edits as de

PATH_TEMPLATES = ("Circle", "Figure-8", "S-curve", "Straight then turn")
CURRENT_SLOTS = "Current slots"


@dataclass(frozen=True)
class Entry:
    """One mark on the timeline: source 'schedule' (leader.schedule) or 'events', index n in that list,
    time t s as written, kind ('leader', 'formation', 'edge', 'pin', 'fail') and what it does in words."""
    source: str
    n: int
    t: float
    kind: str
    text: str

    @property
    def where(self) -> str:
        """The preset path of the entry ('leader.schedule.0', 'events.2'), for messages."""
        return f"leader.schedule.{self.n}" if self.source == "schedule" else f"events.{self.n}"


def _event_text(ev) -> str:
    if ev.formation is not None:
        return f"new formation ({len(ev.formation)} slots)"
    w = float(ev.weight or 0.0)
    if ev.edge is not None:
        j, i = ev.edge
        return f"R{i} stops hearing R{j} (a_{i}{j} = 0)" if w == 0 else f"R{i} hears R{j} with a_{i}{j} = {w:g}"
    if ev.pin is not None:
        i = ev.pin
        return f"the leader stops pinning R{i} (b_{i} = 0)" if w == 0 else f"the leader pins R{i} with b_{i} = {w:g}"
    return f"R{ev.fail} fails (stops, sends nothing)"


def entries(p: Preset) -> list[Entry]:
    """The schedule's entries and the events in time order (a schedule entry before an event at the same
    time; same-time events in the preset's order, the order they apply in)."""
    out = [Entry("schedule", n, float(e.t), "leader", f"the leader drives v = {e.v:g} m/s, ω = {e.omega:g} rad/s")
           for n, e in enumerate(p.leader.schedule or [])]
    out += [Entry("events", n, float(ev.t), ev.kind, _event_text(ev)) for n, ev in enumerate(p.events or [])]
    return sorted(out, key=lambda e: (e.t, e.source != "schedule", e.n))


def label(e: Entry) -> str:
    """An entry as one line of a chooser: 't = 20 s · new formation (4 slots)'."""
    return f"t = {e.t:g} s · {e.text}"


# ---------------------------------------------------------------- times

def on_grid(p: Preset, t: object, where: str) -> float:
    """t (s) checked to lie in the run (0 <= t < duration) and rounded to the grid k T; PresetError naming
    where.t otherwise."""
    D, T = float(p.duration), float(p.mpc.T)
    last = (math.ceil(D / T - 1e-9) - 1) * T
    span = f"give a time from 0 to {last:g} s"
    try:
        t = float(t)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise PresetError([f"{where}.t: {t!r} is not a number; {span}"]) from None
    if not math.isfinite(t):
        raise PresetError([f"{where}.t: {t} is not a finite number of seconds; {span}"])
    if t < 0:
        raise PresetError([f"{where}.t: {t:g} s is negative; {span}"])
    k = round(t / T)
    if k * T >= D - 1e-9 * T:
        raise PresetError([f"{where}.t: {t:g} s is at or after the end of the run ({D:g} s), where it would do "
                           f"nothing; {span} (or make the run longer: duration)"])
    return round(max(k, 0) * T, 9)


def twist_at(p: Preset, t: float) -> tuple[float, float]:
    """The leader's (v m/s, omega rad/s) in force at time t (s) by the design's schedule."""
    v, w = float(p.leader.v), float(p.leader.omega)
    for e in p.leader.schedule or []:
        if e.t <= t + 1e-9 * p.mpc.T:
            v, w = float(e.v), float(e.omega)
    return v, w


# ---------------------------------------------------------------- events added at a time

def _follower(p: Preset, i: int, where: str) -> int:
    M = len(p.followers)
    if not 0 <= i < M:
        raise PresetError([f"{where}: there is no R{i + 1} (followers are R1..R{M})"])
    return int(i) + 1


def add_event(p: Preset, event: dict) -> Preset:
    """A new event (a preset event dict with 't'), its time checked and put on the grid; it goes after the
    events already at that time (so it applies last there)."""
    where = f"events.{len(p.events or [])}"
    ev = dict(event, t=on_grid(p, event.get("t"), where))
    return de.edit(p, lambda d: d.setdefault("events", []).append(ev))


def formation_here(p: Preset, t: float, pattern: str = CURRENT_SLOTS, spacing: float = 0.3) -> Preset:
    """From t (s) on the formation takes the design's current slots ('Current slots') or a template's
    (design_edits.TEMPLATES, neighbours spacing m apart)."""
    if pattern == CURRENT_SLOTS:
        offs = np.array([f.offset for f in p.followers], float).reshape(-1, 2)
    else:
        offs = de.template_offsets(pattern, len(p.followers), float(spacing))
    return add_event(p, {"t": t, "formation": [[round(float(x), 6), round(float(y), 6)] for x, y in offs]})


def drop_link_here(p: Preset, t: float, sender: int | None, receiver: int) -> Preset:
    """From t (s) on receiver (0-based) no longer hears sender (0-based; None: the leader, whose pin b_i is
    lost): an edge or pin event with weight 0."""
    i = _follower(p, receiver, "events: receiver")
    if sender is None:
        return add_event(p, {"t": t, "pin": i, "weight": 0})
    j = _follower(p, sender, "events: sender")
    return add_event(p, {"t": t, "edge": [j, i], "weight": 0})


def fail_here(p: Preset, t: float, robot: int) -> Preset:
    """From t (s) on follower robot (0-based) fails: it stops and sends nothing."""
    return add_event(p, {"t": t, "fail": _follower(p, robot, "events.fail")})


def links_at(A: np.ndarray, B: np.ndarray) -> list[tuple[int | None, int]]:
    """The links of a graph as (sender (None: the leader), receiver), 0-based: the leader's pins first."""
    out: list[tuple[int | None, int]] = [(None, int(i)) for i in np.flatnonzero(np.asarray(B) > 0)]
    A = np.asarray(A)
    out += [(int(j), int(i)) for i, j in zip(*np.nonzero(A > 0), strict=True)]
    return out


def link_label(link: tuple[int | None, int]) -> str:
    """'L → R1' or 'R1 → R3' (sender → receiver)."""
    j, i = link
    return f"{'L' if j is None else f'R{j + 1}'} → R{i + 1}"


# ---------------------------------------------------------------- editing and removing an entry

def _find(p: Preset, source: str, n: int) -> None:
    size = len(p.leader.schedule or []) if source == "schedule" else len(p.events or [])
    if source not in ("schedule", "events") or not 0 <= n < size:
        raise PresetError([f"{source}: there is no entry {n + 1} (there are {size})"])


def edit_entry(p: Preset, source: str, n: int, *, t: float | None = None, v: float | None = None,
               omega: float | None = None, weight: float | None = None, robot: int | None = None) -> Preset:
    """Entry n of the schedule or of the events with a new time t (s, checked and put on the grid), twist
    (v m/s, omega rad/s: schedule), weight (edge, pin) or follower (robot, 0-based: pin, fail); None leaves
    a value as it is. The schedule is kept in time order."""
    _find(p, source, n)
    where = f"leader.schedule.{n}" if source == "schedule" else f"events.{n}"
    tt = None if t is None else on_grid(p, t, where)

    def fn(d):
        if source == "schedule":
            row = d["leader"]["schedule"][n]
            for key, val in (("t", tt), ("v", v), ("omega", omega)):
                if val is not None:
                    row[key] = float(val)
            d["leader"]["schedule"].sort(key=lambda r: r["t"])
            return
        ev = d["events"][n]
        if tt is not None:
            ev["t"] = tt
        if weight is not None:
            if "weight" not in ev:
                raise PresetError([f"{where}.weight: a '{p.events[n].kind}' event has no weight"])  # type: ignore[index]
            ev["weight"] = float(weight)
        if robot is not None:
            who = next((k for k in ("pin", "fail") if k in ev), None)
            if who is None:
                raise PresetError([f"{where}: only a pin or fail event names one robot"])
            ev[who] = _follower(p, robot, f"{where}.{who}")
    return de.edit(p, fn)


def set_formation(p: Preset, n: int) -> Preset:
    """Event n (a formation event) takes the design's current slots."""
    _find(p, "events", n)
    if p.events[n].formation is None:     # type: ignore[index]
        raise PresetError([f"events.{n}: not a formation event"])
    offs = [[round(float(f.offset[0]), 6), round(float(f.offset[1]), 6)] for f in p.followers]

    def fn(d):
        d["events"][n]["formation"] = offs
    return de.edit(p, fn)


def remove_entry(p: Preset, source: str, n: int) -> Preset:
    """Entry n of the schedule or of the events removed (an emptied list is left out of the preset)."""
    _find(p, source, n)

    def fn(d):
        node, key = (d["leader"], "schedule") if source == "schedule" else (d, "events")
        del node[key][n]
        if not node[key]:
            del node[key]
    return de.edit(p, fn)


# ---------------------------------------------------------------- the schedule as a table

def add_schedule_row(p: Preset, t: float) -> Preset:
    """A new schedule row at t (s, checked, on the grid) with the twist in force there (edit it next)."""
    n = len(p.leader.schedule or [])
    tt = on_grid(p, t, f"leader.schedule.{n}")
    if any(abs(e.t - tt) < 1e-9 for e in p.leader.schedule or []):
        raise PresetError([f"leader.schedule.{n}.t: there is a row at {tt:g} s already; edit that one"])
    v, w = twist_at(p, tt)

    def fn(d):
        rows = d["leader"].setdefault("schedule", [])
        rows.append({"t": tt, "v": v, "omega": w})
        rows.sort(key=lambda r: r["t"])
    return de.edit(p, fn)


def next_row_time(p: Preset, now: float) -> float:
    """Where 'Add row' puts a row: at now (s) when the run is under way, else halfway between the last
    row (or 0) and the end of the run, on the grid."""
    T = float(p.mpc.T)
    if now > T / 2:
        return now
    last = max([0.0] + [float(e.t) for e in p.leader.schedule or []])
    return round(round((last + float(p.duration)) / 2 / T) * T, 9)


def set_schedule_row(p: Preset, n: int, t: float, v: float, omega: float) -> Preset:
    """Row n of the schedule set to (t s, v m/s, omega rad/s)."""
    return edit_entry(p, "schedule", n, t=t, v=v, omega=omega)


# ---------------------------------------------------------------- the leader's path templates

def path_schedule(kind: str, v: float, turn: float, duration: float, T: float) -> tuple[float, list[dict]]:
    """(omega at t = 0, schedule rows) of a named leader path at speed v (m/s) turning at |omega| = turn
    (rad/s): Circle: turn throughout; Figure-8: one circle left, then right from 2 pi / turn; S-curve: half a
    circle left, half right from pi / turn, straight from 2 pi / turn; Straight then turn: straight for the
    first third of the run, then turning. Times on the grid; PresetError when the path does not fit."""
    if kind not in PATH_TEMPLATES:
        raise PresetError([f"leader path: unknown template {kind!r}; choose one of {', '.join(PATH_TEMPLATES)}"])
    v, turn = float(v), float(turn)
    if not math.isfinite(v):
        raise PresetError(["leader.v: not a finite speed"])
    if not (math.isfinite(turn) and turn > 0):
        raise PresetError([f"leader.omega: turn rate {turn:g} rad/s; give |omega| > 0"])

    def grid(t: float) -> float:
        return round(round(t / T) * T, 9)

    lap = 2 * math.pi / turn
    rows = {"Circle": [], "Figure-8": [(lap, -turn)], "S-curve": [(lap / 2, -turn), (lap, 0.0)],
            "Straight then turn": [(duration / 3, turn)]}[kind]
    w0 = 0.0 if kind == "Straight then turn" else turn
    out = [{"t": grid(t), "v": v, "omega": w} for t, w in rows]
    late = [r["t"] for r in out if r["t"] >= duration - 1e-9 * T]
    if late:
        raise PresetError([f"duration: the {kind} at |omega| = {turn:g} rad/s changes course at {late[-1]:g} s, "
                           f"at or after the end of the run ({duration:g} s); make the run longer than "
                           f"{late[-1]:g} s or turn faster"])
    return w0, out


def set_leader_path(p: Preset, kind: str, v: float, turn: float) -> Preset:
    """The leader's v, omega and schedule from a path template (see path_schedule); its start pose kept."""
    w0, rows = path_schedule(kind, v, turn, float(p.duration), float(p.mpc.T))

    def fn(d):
        d["leader"]["v"], d["leader"]["omega"] = float(v), w0
        if rows:
            d["leader"]["schedule"] = rows
        else:
            d["leader"].pop("schedule", None)
    return de.edit(p, fn)


# ---------------------------------------------------------------- plots

LOW, HIGH = -1.0, 2.0    # the change series' two levels, below and above its own scale's fixed range [0, 1]


def vertical_lines(x: np.ndarray, ys: list[np.ndarray], times) -> tuple[np.ndarray, list[np.ndarray]]:
    """The plot's columns with one more series that draws a vertical line at each of times (s) inside
    [x[0], x[-1]]: two samples at each time (the other series interpolated there) where the new series
    jumps between LOW and HIGH. Drawn on a scale of its own fixed to [0, 1] (panels.timeline.CHANGE_SCALE),
    the jumps cross the whole plot and the stretches between them lie outside it, clipped. No NaN: uPlot
    (1.6) takes a NaN for a number (a leading one spoils the axis range, inner ones do not break the line).
    x (n,) increasing; ys a list of (n,) arrays; returns (x', ys + [the change series])."""
    x = np.asarray(x, np.float64)
    tt = np.unique(np.array([t for t in times if len(x) and x[0] <= t <= x[-1]], np.float64))
    if not len(tt):
        return x, [*ys, np.full(len(x), LOW)]
    at = np.searchsorted(x, tt, side="right")      # after the samples at that time (a step's both ends)
    idx = np.repeat(at, 2)
    x2 = np.insert(x, idx, np.repeat(tt, 2))
    out = [np.insert(np.asarray(y, np.float64), idx, np.repeat(np.interp(tt, x, y), 2)) for y in ys]
    level = np.searchsorted(tt, x, side="left") % 2           # the changes passed before each sample, odd: HIGH
    k = np.arange(len(tt))
    jumps = np.c_[k % 2, (k + 1) % 2].ravel()                  # before and after each change
    line = np.insert(np.where(level == 1, HIGH, LOW), idx, np.where(jumps == 1, HIGH, LOW))
    return x2, [*out, line]
