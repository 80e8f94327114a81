"""What a session shows and how it is being edited: the view state and the typing buffer (no viser)."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from core import Preset

from .intents import SetParam

TYPING_PAUSE = 0.6   # s: a typed value is applied once the user stops typing this long


@dataclass
class ViewState:
    """selected: -1 the leader, else a follower (0-based); drag_mode: which gizmos the mouse drags; show:
    trails / prediction / edges; follow: the camera follows the leader, at follow_offsets (look-at
    offset from the leader, camera offset from the look-at, m); adj_row: the row of A edited beyond
    MATRIX_MAX followers; held: gizmos a drag holds ('slot' | 'start' | 'obstacle', robot or obstacle), left
    alone by redraws."""
    selected: int = 0
    drag_mode: str = "Slots"
    show: dict[str, bool] = field(default_factory=lambda: {"trails": True, "prediction": True, "edges": True})
    follow: bool = False
    follow_offsets: tuple[np.ndarray, np.ndarray] | None = None
    adj_row: int = 0
    held: set[tuple[str, int | None]] = field(default_factory=set)
    presentation: bool = False
    wide_plots: bool = False                              # four plots beside the scene
    log_scale: bool = False
    edge_from: int | None | Literal["none"] = "none"    # a first robot clicked for an edge ('none': none yet)
    scrub_t: float | None = None                          # showing the run at this time (s); None: live
    obstacle: int = 0                                     # the obstacle the Design tab edits (0-based)
    hidden: bool = False                                  # the page is off screen: nothing is drawn
    pause_hidden: bool = False                            # ... and the run pauses until it is back
    paused_by_hiding: bool = False                        # the run was playing when the page went away
    event: int = 0                                        # the timeline entry the Timeline tab edits (0-based)

    def clamp(self, M: int, obstacles: int = 0) -> None:
        """Keep the selection and the edited row inside a formation of M followers (and the obstacle chosen
        among the design's)."""
        self.selected = min(self.selected, M - 1)
        self.adj_row = min(self.adj_row, M - 1)
        self.obstacle = max(0, min(self.obstacle, obstacles - 1))


class UndoHistory:
    """Designs before (undo) and after (redo) the current one, at most ``cap`` each."""

    def __init__(self, cap: int = 100) -> None:
        self.cap = cap
        self._back: list[Preset] = []
        self._forward: list[Preset] = []

    def push(self, before: Preset) -> None:
        """An edit is about to replace ``before``: it can be undone; what was undone is forgotten."""
        if self._back and self._back[-1] is before:
            return
        self._back = (self._back + [before])[-self.cap:]
        self._forward.clear()

    def undo(self, current: Preset) -> Preset | None:
        if not self._back:
            return None
        self._forward.append(current)
        return self._back.pop()

    def redo(self, current: Preset) -> Preset | None:
        if not self._forward:
            return None
        self._back.append(current)
        return self._forward.pop()

    @property
    def counts(self) -> tuple[int, int]:
        """(steps that can be undone, steps that can be redone)."""
        return len(self._back), len(self._forward)


class TypingBuffer:
    """Keystrokes per preset path; a path's last value is due once typing has paused TYPING_PAUSE s."""

    def __init__(self) -> None:
        self._due: dict[str, tuple[float, SetParam]] = {}

    def add(self, intent: SetParam) -> None:
        """Note a keystroke: its value is due TYPING_PAUSE s from now."""
        self._due[intent.path] = (time.perf_counter() + TYPING_PAUSE, intent)

    @property
    def pending(self) -> set[str]:
        """The preset paths with typed values not yet applied."""
        return set(self._due)

    def take(self, force: bool = False) -> list[SetParam]:
        """The values due (all of them with force), removed from the buffer, as untyped SetParams."""
        now = time.perf_counter()
        out = []
        for path, (due, intent) in list(self._due.items()):
            if force or now >= due:
                del self._due[path]
                out.append(SetParam(intent.path, intent.value, typed=False))
        return out
