"""Top of the panel: the design's title, the run's status, Play / Pause / Step / Reset and the speed."""
from __future__ import annotations

from collections.abc import Callable

import viser

from core import Preset

from .. import intents as it
from ..player import SPEEDS
from ..text import md_escape
from .wiring import Wiring, set_if_changed

_RUN: dict[str, Callable[[], it.Intent]] = {"Play": it.Play, "Pause": it.Pause, "Step": it.Step, "Reset": it.Reset}


class RunBar:
    """Handles: title, status (markdown), run (button group), speed (dropdown)."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring, speed: str):
        self.title = gui.add_markdown("")
        self.status = gui.add_markdown("")
        self.run = gui.add_button_group("Run", tuple(_RUN))
        wiring.on_click(self.run, lambda ev: _RUN[ev.target.value]())
        self.speed = gui.add_dropdown("Speed", SPEEDS, initial_value=speed,
                                      hint="Simulated seconds per wall-clock second; 'max' runs as fast as possible")
        wiring.on_update(self.speed, lambda ev: it.SetSpeed(ev.target.value))

    def show_title(self, p: Preset) -> None:
        """The design's name, robot count, scheme and solver."""
        set_if_changed(self.title, "content", f"### {md_escape(p.name)}\n{len(p.followers)} followers · scheme "
                                              f"*{p.coordination.scheme}* · solver *{p.solver.method}*")

    def show_status(self, t: float, duration: float, state: str, speed: str | None, spanning: str,
                    message: str) -> None:
        """t and duration in s; state in words; speed shown while playing; spanning: the graph's line."""
        lines = [f"**t = {t:.1f} s** / {duration:g} s · {state}" + (f" · speed {speed}" if speed else ""), spanning]
        if message:
            lines.append(f"**{md_escape(message)}**")
        set_if_changed(self.status, "content", "\n\n".join(lines))

    def show_speed(self, speed: str) -> None:
        """The speed chooser shows speed."""
        set_if_changed(self.speed, "value", speed)
