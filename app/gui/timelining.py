"""The session's handlers of the Timeline tab's intents (the worker calls them): changes added at the
current time, the selected entry edited or deleted, the leader's schedule as a table, path templates.

Each is an ``editing.timeline_edit`` made through ``designing.apply_edit``: undoable, validated, and a
refusal names the field and leaves the design as it was.
"""
from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

from . import designing
from . import intents as it
from . import timeline_edits as tl
from .editing import timeline_edit

if TYPE_CHECKING:
    from .session import Session


def handlers(s: Session) -> dict[type, Callable[[Any], Any]]:
    """The handler of each timeline intent, bound to the session."""
    table: dict[type, Callable[..., Any]] = {
        it.SelectEvent: _select,
        **dict.fromkeys((it.AddEventHere, it.EditEvent, it.RemoveEvent, it.EditScheduleRow, it.AddScheduleRow,
                         it.RemoveScheduleRow, it.ApplyLeaderPath), _edit),
    }
    return {k: partial(fn, s) for k, fn in table.items()}


def now(s: Session) -> float:
    """The current time (s): the time slider's when it shows the past, else the run's."""
    return float(s.sim_t if s.view.scrub_t is None else s.view.scrub_t)


def _select(s: Session, i: it.SelectEvent) -> None:
    if 0 <= i.index < len(tl.entries(s.preset)):
        s.view.event = i.index
        designing.show_design(s)


def _edit(s: Session, i: it.Intent) -> None:
    e = timeline_edit(i, round(now(s), 9), s.view.event)
    if e is None:
        return
    before = tl.entries(s.preset)
    chosen = before[s.view.event] if 0 <= s.view.event < len(before) else None
    if not designing.apply_edit(s, e):
        return
    after = tl.entries(s.preset)
    if isinstance(i, it.AddEventHere):         # the new event, to edit next
        key = ("events", len(s.preset.events or []) - 1)
    elif isinstance(i, it.EditEvent) and chosen is not None:
        key = (chosen.source, chosen.n)
        if chosen.source == "schedule" and i.t is not None:   # the schedule is kept sorted: find the row by time
            key = next(((x.source, x.n) for x in after if x.source == "schedule"
                        and abs(x.t - tl.on_grid(s.preset, i.t, "t")) < 1e-9), key)
    else:
        key = None
    idx = next((k for k, x in enumerate(after) if (x.source, x.n) == key), None)
    s.view.event = idx if idx is not None else max(0, min(s.view.event, len(after) - 1))
    designing.show_design(s)
    s._dirty.add("plots")                      # a change at or before now: its line in the plots at once
