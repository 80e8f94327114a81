"""The session's handlers of the run-control intents: Play, Pause, Step, Reset, speed (the worker calls
them), and how a run ends (finished, diverging, stopped by the engine)."""
from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

from . import designing
from . import intents as it
from .live import LiveRun

if TYPE_CHECKING:
    from .session import Session


def handlers(s: Session) -> dict[type, Callable[[Any], Any]]:
    """The handler of each run-control intent, bound to the session."""
    table: dict[type, Callable[..., Any]] = {it.Play: play, it.Pause: pause, it.Step: step, it.Reset: reset,
                                             it.SetSpeed: speed, it.TabVisibility: visibility,
                                             it.SetPauseHidden: pause_hidden, it.TogglePlay: toggle_play}
    return {k: partial(fn, s) for k, fn in table.items()}


def new_run(s: Session) -> None:
    """A fresh run of the current design at t = 0."""
    s.live = LiveRun(s.scenario)
    s.message = ""
    s._diverging = False
    s._dirty |= {"scene", "plots", "status"}


def restart(s: Session) -> None:
    """A fresh run at t = 0 (Reset, or Play / Step after the end): the prediction drawn was from an old run's
    present, so the design is predicted again from t = 0."""
    s.new_run()
    if s.pred_from_present:
        s.request_prediction()


def changed_live(s: Session) -> None:
    """The design changed under a running run: what was said about the old design no longer holds."""
    if s.message:
        s.message = ""
        s._diverging = False
        s._dirty.add("status")


def run_ended(s: Session, why: str) -> None:
    s.player.stop()
    sim = s.live.sim
    if why == "finished":
        s.message = f"Run finished at t = {sim.t:.1f} s."
        late = s.live.divergence()
        if late is not None:
            s.message = f"Run finished at t = {sim.t:.1f} s, but it diverged: {late}"
            if not s.live.watching:           # who chose to watch it diverge was told already
                s.notify("The run diverged", s.message, color="red", seconds=None)
    elif sim.stopped:
        s.message = f"Run stopped: {why}"
        s.notify("The run diverged", s.message + ". Change the design and press Reset.", color="red",
                 seconds=None)
    else:
        s._diverging = True
        s.message = f"Run stopped at t = {sim.t:.2f} s: {why}; the design diverges"
        s.notify("The run diverged", s.message + ". Press Play to watch it diverge, or change the design "
                 "and press Reset.", color="red", seconds=None)
    designing.show_design(s)


def play(s: Session, _: it.Play) -> None:
    if s.live.sim.done:
        if s.live.sim.stopped:
            s.notify("Run stopped", "This run diverged; press Reset to start again.", color="orange")
            return
        restart(s)
    if s._diverging:        # the user asked to watch: the run goes on until the engine stops it
        s.live.watching = True
    else:
        s.message = ""
    s.player.play()
    s.view.scrub_t = None
    designing.show_design(s)


def pause(s: Session, _: it.Pause) -> None:
    s.player.stop()
    designing.show_design(s)


def toggle_play(s: Session, _: it.TogglePlay) -> None:
    if s.player.playing:
        pause(s, it.Pause())
    else:
        play(s, it.Play())


def step(s: Session, _: it.Step) -> None:
    s.player.stop()
    sim = s.live.sim
    if sim.done and not sim.stopped:
        restart(s)
    s.view.scrub_t = None
    if s.live.sim.done:
        return
    if s._diverging:
        s.live.watching = True
    why = s.live.step()
    s._dirty |= {"scene", "plots", "status"}
    if why is not None or s.live.sim.done:
        run_ended(s, why or "finished")
    designing.show_design(s)


def reset(s: Session, _: it.Reset) -> None:
    s.player.stop()
    s.view.scrub_t = None
    restart(s)
    designing.show_design(s)


def speed(s: Session, i: it.SetSpeed) -> None:
    if s.player.set_speed(i.speed):
        s.views.panels.run.show_speed(i.speed)


def visibility(s: Session, i: it.TabVisibility) -> None:
    """The page went off screen: draw nothing (and pause, if chosen); back: resume and draw everything."""
    v = s.view
    if v.hidden == (not i.visible) or getattr(s.client, "shared", False):
        return
    v.hidden = not i.visible
    if v.hidden:
        if v.pause_hidden and s.player.playing:
            s.player.stop()
            v.paused_by_hiding = True
        return
    if v.paused_by_hiding and not s.live.sim.done:
        s.player.play()
    v.paused_by_hiding = False
    s._dirty |= {"scene", "plots", "status"}


def pause_hidden(s: Session, i: it.SetPauseHidden) -> None:
    s.view.pause_hidden = i.on
