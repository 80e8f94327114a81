"""Playing a live run in real time: speed, pacing and why a run stopped (no viser)."""
from __future__ import annotations

import time

from .live import LiveRun

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x", "max")

STEP_BUDGET = 0.035      # s of stepping per worker iteration, so that drawing and intents keep their turn
MAX_BURST, MAX_REST = 0.01, 0.03   # 'max' steps for MAX_BURST s, then rests MAX_REST s: a quarter of a core
REST = 0.004             # s the worker rests between iterations while playing (leaves the GIL to the server)
MAX_LAG = 0.5            # s: a run that cannot keep up re-anchors instead of building a debt


class Player:
    """Whether the run plays, at which speed (one of SPEEDS), and the anchor that paces it:
    simulated time t should be anchor_t + (now - anchor_wall) x speed."""

    def __init__(self, speed: str = "1x"):
        self.playing = False
        self.speed = speed
        self._anchor: tuple[float, float] | None = None

    def set_speed(self, speed: str) -> bool:
        """Play at speed from now on (False: not one of SPEEDS, nothing changed)."""
        if speed not in SPEEDS:
            return False
        self.speed = speed
        self._anchor = None
        return True

    def play(self) -> None:
        """Start playing, paced from now."""
        self.playing = True
        self._anchor = None

    def stop(self) -> None:
        """Stop playing."""
        self.playing = False

    def _target(self, live: LiveRun) -> float:
        now = time.perf_counter()
        if self._anchor is None:
            self._anchor = (now, live.sim.t)
        wall, t0 = self._anchor
        return t0 + (now - wall) * float(self.speed[:-1])

    def rest(self) -> float:
        """Seconds the worker rests after an iteration while playing: at 'max', three times its burst, so that
        a tab running as fast as it can takes a quarter of a core, not a whole one."""
        return MAX_REST if self.speed == "max" else REST

    def advance(self, live: LiveRun) -> str | None:
        """Step while the run is behind its pace, within STEP_BUDGET s ('max': as fast as possible for MAX_BURST
        s); the run is a period ahead of the clock, so Play moves the robots at once. Returns why the run
        stopped (divergence, end), None while it goes on."""
        end = time.perf_counter() + (MAX_BURST if self.speed == "max" else STEP_BUDGET)
        while self.playing and time.perf_counter() < end:
            if self.speed != "max" and live.sim.t >= self._target(live) + live.scenario.T - 1e-12:
                break
            if live.sim.done:
                return "finished"
            why = live.step()
            if why is not None:
                return why
            if live.sim.done:
                return "finished"
        if self.speed != "max" and self.playing and self._target(live) - live.sim.t > MAX_LAG:
            self._anchor = None
        return None
