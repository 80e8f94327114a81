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
        self.time = gui.add_slider("Time (s)", min=0.0, max=30.0, step=0.1, initial_value=0.0,
                                   hint="Drag back to see the run as it was (the scene and the values at that "
                                        "time); drag to the end or press Play to return")
        wiring.on_update(self.time, lambda ev: it.Scrub(float(ev.target.value)))

    def show_title(self, p: Preset) -> None:
        """The design's name, robot count, scheme and solver."""
        set_if_changed(self.title, "content", f"### {md_escape(p.name)}\n{len(p.followers)} followers · scheme "
                                              f"*{p.coordination.scheme}* · solver *{p.solver.method}*")

    def show_status(self, t: float, duration: float, state: str, speed: str | None, spanning: str,
                    message: str) -> None:
        """t and duration in s; state in words; speed shown while playing; spanning: the graph's line."""
        lines = [f"**t = {t:.1f} s** / {duration:g} s · {state}" + (f" · speed {speed}" if speed else ""), spanning]
        if message.strip():      # '** a **' is not bold in markdown: the page showed the asterisks
            lines.append(f"**{md_escape(message.strip())}**")
        set_if_changed(self.status, "content", "\n\n".join(lines))

    def show_time(self, t: float, duration: float, step: float, scrub_t: float | None) -> None:
        """The time slider: the run's length, and the time shown (scrub_t, else the run's time t), s."""
        set_if_changed(self.time, "max", float(duration))
        set_if_changed(self.time, "step", float(step))
        set_if_changed(self.time, "value", float(min(t if scrub_t is None else scrub_t, duration)))

    def show_speed(self, speed: str) -> None:
        """The speed chooser shows speed."""
        set_if_changed(self.speed, "value", speed)
