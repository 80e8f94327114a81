"""The Timeline tab's intents (handled by app.gui.timelining), part of app.gui.intents.Intent."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class AddEventHere:
    """A change at the current time (the time slider's when it shows the past): kind 'formation' (pattern:
    timeline_edits.CURRENT_SLOTS or a template, spacing m), 'link' (receiver no longer hears sender, -1: the
    leader's pin is lost) or 'fail' (robot); robots 0-based."""
    kind: Literal["formation", "link", "fail"]
    pattern: str = "Current slots"
    spacing: float = 0.3
    sender: int = -1
    receiver: int = 0
    robot: int = 0


@dataclass(frozen=True)
class SelectEvent:
    """The timeline entry the Timeline tab edits (an index into timeline_edits.entries)."""
    index: int


@dataclass(frozen=True)
class EditEvent:
    """The selected timeline entry's time (s), the leader's twist (v m/s, omega rad/s), weight or robot
    (0-based); None leaves it; slots: a formation event takes the design's current slots."""
    t: float | None = None
    v: float | None = None
    omega: float | None = None
    weight: float | None = None
    robot: int | None = None
    slots: bool = False


@dataclass(frozen=True)
class RemoveEvent:
    """Delete the selected timeline entry."""


@dataclass(frozen=True)
class EditScheduleRow:
    """Row n (0-based) of the leader's schedule typed in: (t s, v m/s, omega rad/s)."""
    n: int
    row: tuple[float, float, float]


@dataclass(frozen=True)
class AddScheduleRow:
    """A schedule row at the current time (at t = 0: halfway through the rest of the run)."""


@dataclass(frozen=True)
class RemoveScheduleRow:
    """Remove row n (0-based; -1: the last) of the leader's schedule."""
    n: int = -1


@dataclass(frozen=True)
class ApplyLeaderPath:
    """The leader's path from a template (timeline_edits.PATH_TEMPLATES) at speed v m/s, turning at |omega| =
    turn rad/s."""
    kind: str
    v: float
    turn: float
