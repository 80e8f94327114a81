"""One browser tab: its design, its live run, one worker thread that owns both and all drawing.

GUI callbacks only post intents (``app.gui.intents``); the worker takes them from the queue, hands each
to the handler its type maps to, advances the run at the chosen speed and draws at a few fixed rates.
The predictor re-simulates the whole run in its own thread and posts the result back to the worker.

The public surface, for the designer and for tests: ``post``, ``wait_idle``, ``close``, ``on_intent``;
the state ``preset``, ``scenario``, ``live`` / ``sim``, ``view``, ``playing``, ``speed``, ``message``,
``status``; the record of what was said and drawn (``notifications``, ``errors``, ``latencies``,
``drag_events``, ``pred_*``); and ``views``, the handles a test may inspect.
"""
from __future__ import annotations

import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from functools import partial
from typing import Any, Literal

import viser

from core import Preset, Result, Scenario

from . import designing, exporting, lessoning, running, timelining
from . import intents as it
from .live import LiveRun
from .panels.graph import spanning_text
from .panels.wiring import Wiring
from .player import Player
from .predictor import Predictor
from .state import TypingBuffer, UndoHistory, ViewState
from .student import StudentState
from .views import Views

log = logging.getLogger(__name__)

# Drawing rates while a run plays (Hz). What a playing tab sends is what these allow (issue 11): the scene
# at SCENE_HZ while the process serves few tabs, falling to CROWD_SCENE_HZ as more share it; the trails'
# head, the plots (a rate a person reads) and the status line slower. A change the user made is drawn at once.
SCENE_HZ, CROWD_SCENE_HZ, TRAIL_HZ, PLOT_HZ, STATUS_HZ = 25.0, 10.0, 5.0, 1.0, 1.0
# intents that leave typed values waiting (any other applies them first)
_NO_FLUSH = (it.SlotDrag, it.StartDrag, it.SetSpeed, it.PredictionReady, it.PredictionFailed, it.AnalysisReady)
NotifyColor = Literal["red", "orange", "blue", "green"]
_ROUTINE = (it.PredictionReady, it.PredictionFailed, it.AnalysisReady, it.Sync)   # need no status drawn at once


class Session:
    """A tab's design and run. Only the worker thread changes them; other threads read and post."""

    def __init__(self, designer: Any, client: viser.ClientHandle, preset: Preset,
                 allowed: Callable[[Any], bool] | None = None):
        """allowed(client): whether a tab may change this session (None: any; a lecture: its lecturer's)."""
        self.designer = designer
        self.client = client
        self.client_id = client.client_id
        self.preset = preset
        self.scenario = Scenario.from_preset(preset)
        self.live = LiveRun(self.scenario)
        self.view = ViewState()
        self.player = Player()
        self.typing = TypingBuffer()
        self.undo = UndoHistory()
        self.message = ""                                  # why the run stopped or that it finished
        self._diverging = False
        self.closed = False
        self.errors: list[str] = []                        # internal errors (diagnosis, tests)
        self.notifications: list[tuple[str, str]] = []    # (title, body) sent to the page
        self.latencies: list[float] = []                   # drag end -> its prediction drawn, s
        self.drag_events: list[tuple[str, int]] = []       # (phase, robot) of slot drags
        self.pred_gen_requested = self.pred_gen_drawn = 0
        self.analysis_gen = 0                              # the newest design analysis asked for
        self.pred_result: Result | None = None
        self.ghost: Result | None = None                   # a kept predicted run, compared with
        self._drag_end: tuple[int, float] | None = None     # (generation, perf_counter at the drag's end)
        self._last_pred = 0.0
        self.pred_from_present = False          # the last prediction asked for starts at the live run's present
        # drag -> redraw (issue 25): (gen, perf_counter() when the drag message came) of drags waiting for a
        # prediction update, and the s from such a message to the first update drawn after it
        self._redraw_wait: list[tuple[int, float]] = []
        self.redraws: deque[float] = deque(maxlen=10_000)
        self._observers: list[Callable[[it.Intent], None]] = []
        self._dirty = {"scene", "plots", "status"}
        self._q: queue.Queue[it.Intent] = queue.Queue()
        self.lesson = lessoning.LessonState()              # the Lesson tab's lesson (none at first)
        self.student = StudentState()                      # the tab's student, once its browser told (app.gui.student)
        self._handlers = self._handler_table()
        wiring = Wiring(post=self.post, report=self.report) if allowed is None else \
            Wiring(post=self.post, report=self.report, allowed=allowed)
        self.views = Views(client, wiring, partial(designing.on_drag, self), lambda r: self.post(it.ClickRobot(r)),
                           preset, self.player.speed)
        self.views.rebuild(preset, self.scenario, self.view)
        self.views.fit_camera(preset, "run", self.live, None)        # the grid for the whole run
        designing.set_view(self, it.SetView("follow"))              # then the formation, large, followed
        self.predictor = Predictor(lambda gen, res, r, r_nu, part: self.post(it.PredictionReady(gen, res, r, r_nu,
                                                                                               part)),
                                   lambda gen, e: self.post(it.PredictionFailed(gen, e)),
                                   name=f"predict-{self.client_id}", pool=getattr(designer, "predictions", None))
        designing.show_design(self)
        designing.show_analysis(self)
        self.worker = threading.Thread(target=self._work, name=f"session-{self.client_id}", daemon=True)
        self.worker.start()
        self.request_prediction()

    # ------------------------------------------------------------------ public surface

    @property
    def sim(self):
        """The live Simulation (read it from the worker, or while paused)."""
        return self.live.sim

    @property
    def sim_t(self) -> float:
        """Simulated time now, s."""
        return self.live.sim.t

    @property
    def sim_k(self) -> int:
        """Periods simulated so far."""
        return self.live.sim.k

    @property
    def poses(self):
        """The followers' poses now, (M, 3) [m, m, rad] (a copy)."""
        return self.live.sim.poses.copy()

    @property
    def playing(self) -> bool:
        """Whether the run is playing."""
        return self.player.playing

    @property
    def speed(self) -> str:
        """The chosen speed, one of SPEEDS."""
        return self.player.speed

    @property
    def diverging(self) -> bool:
        """Whether the run was stopped (or is watched going on) although the divergence rule says it diverges."""
        return self._diverging

    @property
    def status(self) -> str:
        """'running', 'running (diverging)', 'finished', 'stopped (diverged)', 'stopped: diverging',
        'ready' or 'paused'."""
        sim = self.live.sim
        if self.player.playing:
            return "running (diverging)" if self._diverging else "running"
        if sim.done:
            return "stopped (diverged)" if sim.stopped else "finished"
        if self._diverging:
            return "stopped: diverging"
        return "ready" if sim.k == 0 else "paused"

    @property
    def pending_intents(self) -> int:
        """Intents posted and not yet taken by the worker."""
        return self._q.qsize()

    def preset_json(self) -> str:
        """The design as its canonical JSON text (what Save writes)."""
        return self.preset.to_json()

    def post(self, intent: it.Intent) -> None:
        """Hand an intent to the worker (from any thread)."""
        if self.closed:
            return
        for fn in self._observers:
            fn(intent)
        self._q.put(intent)

    def on_intent(self, fn: Callable[[it.Intent], None]) -> None:
        """Call fn(intent) for every intent posted from now on, in the posting thread."""
        self._observers.append(fn)

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until the worker has handled every intent posted so far."""
        s = it.Sync()
        self.post(s)
        return s.done.wait(timeout)

    def close(self) -> None:
        """Stop the worker and the predictor (the tab closed)."""
        if self.closed:
            return
        self._q.put(it.Stop())
        self.closed = True
        self.predictor.close()
        if threading.current_thread() is not self.worker:
            self.worker.join(timeout=5)

    def spanning_text(self) -> str:
        """The Graph tab's spanning-tree line for the current design."""
        return spanning_text(self.scenario.A, self.scenario.B)

    def notify(self, title: str, body: str, color: NotifyColor | None = None, seconds: float | None = 10.0) -> None:
        """A notification in the page (and in ``notifications``)."""
        self.notifications.append((title, body))
        try:
            self.client.add_notification(title, body, auto_close_seconds=seconds, color=color,
                                         with_close_button=True)
        except Exception:
            pass

    def report(self, where: str, e: BaseException) -> None:
        """An internal error: logged, told to the user; the session keeps running."""
        msg = f"{where}: {type(e).__name__}: {e}"
        self.errors.append(msg)
        log.error("session %s: %s", self.client_id, msg, exc_info=e)
        self.notify("Internal error", f"Something went wrong while {where}. The session keeps running. ({e})",
                    color="red")

    # ------------------------------------------------------------------ the worker

    def _handler_table(self) -> dict[type, Callable[[Any], None]]:
        return {
            **running.handlers(self), it.Sync: lambda i: i.done.set(),
            it.PredictionReady: self._prediction_ready,
            it.PredictionFailed: lambda i: self.report("predicting the run", i.error), **designing.handlers(self),
            **exporting.handlers(self), **timelining.handlers(self), **lessoning.handlers(self),
        }

    def _take(self) -> list[it.Intent]:
        """Every intent waiting; waits up to 40 ms for one while paused."""
        out: list[it.Intent] = []
        try:
            out.append(self._q.get_nowait() if self.player.playing else self._q.get(timeout=0.04))
            while True:
                out.append(self._q.get_nowait())
        except queue.Empty:
            pass
        return out

    def _handle(self, intent: it.Intent) -> None:
        if isinstance(intent, it.SetParam) and intent.typed:
            self.typing.add(intent)
            return
        if not isinstance(intent, _NO_FLUSH):
            self._apply_typed(force=True)
        handler = self._handlers.get(type(intent))
        if handler is None:
            raise TypeError(f"no handler for {intent!r}")
        handler(intent)

    def _apply_typed(self, force: bool = False) -> None:
        for intent in self.typing.take(force):
            designing.edit(self, intent)

    def frame_hz(self) -> float:
        """The scene's drawing rate while playing: SCENE_HZ with up to 2 tabs in this process, then less, down
        to CROWD_SCENE_HZ (the messages of many tabs share one event loop)."""
        tabs = getattr(self.designer, "tabs", None)
        n = tabs() if callable(tabs) else 0
        return SCENE_HZ if n <= 2 else max(CROWD_SCENE_HZ, SCENE_HZ * 2 / n)

    def _work(self) -> None:
        last = dict.fromkeys(("scene", "trail", "plots", "status", "details", "k"), 0.0)
        while not self.closed:
            try:
                intents = self._take()
                for intent in intents:
                    if isinstance(intent, it.Stop):
                        return
                    self._handle(intent)
                self._apply_typed()
                lessoning.follow(self)       # the lesson's step checked on a new design
                if self.player.playing:
                    why = self.player.advance(self.live)
                    self._dirty |= {"plots", "status"}
                    if why is not None:
                        running.run_ended(self, why)
                if self.closed:          # the tab went away while this step ran: draw nothing more
                    return
                self._draw(last, urgent=any(not isinstance(i, _ROUTINE) for i in intents))
                if self.player.playing:  # leave the GIL to the server thread (viser-notes G5)
                    time.sleep(self.player.rest())
            except Exception as e:
                self.player.stop()
                self.report("running the session", e)
                time.sleep(0.1)

    def _draw(self, last: dict[str, float], urgent: bool = False) -> None:
        """Draw what is due; urgent: the user just did something, so the status answers now. Nothing while
        the page is off screen (it is drawn anew when it comes back)."""
        if self.view.hidden:
            return
        now = time.perf_counter()
        playing = self.player.playing
        # while playing, a frame only when the run has stepped since the last one: at 1x (10 steps a second at
        # T = 0.1 s) a frame at every 1 / frame_hz would draw the same poses again
        stepped = self.live.sim.k != last["k"]
        if "scene" in self._dirty or (playing and stepped and now - last["scene"] >= 1 / self.frame_hz()):
            trails = now - last["trail"] >= 1 / TRAIL_HZ or not playing
            self.views.show_frame(self.live, self.view, trails)
            last["scene"], last["k"] = now, self.live.sim.k
            if trails:
                last["trail"] = now
            self._dirty.discard("scene")
        if "plots" in self._dirty and now - last["plots"] >= 1 / PLOT_HZ:
            self.views.show_plots(self.live, self.ghost, self.pred_result, self.view.scrub_t)
            last["plots"] = now
            self._dirty.discard("plots")
        if "status" in self._dirty and (urgent or not playing or now - last["status"] >= 1 / STATUS_HZ):
            details = urgent or not playing or now - last["details"] >= 1 / PLOT_HZ
            self.views.show_status(self.live, self.status, self.player.speed if playing else None, self.message,
                                   self.view.scrub_t, details)
            last["status"] = now
            if details:
                last["details"] = now
            self._dirty.discard("status")

    # ------------------------------------------------------------------ the run

    def new_run(self) -> None:
        """A fresh run of the current design at t = 0."""
        running.new_run(self)

    def run_changed_live(self) -> None:
        """The design changed under a running run: what was said about the old design no longer holds."""
        running.changed_live(self)

    # ------------------------------------------------------------------ the predicted run

    def request_prediction(self) -> int:
        """Re-simulate the current design in the background; returns the request's generation."""
        self._last_pred = time.perf_counter()
        sim = self.live.sim
        self.pred_from_present = 0 < sim.k and not sim.done      # the record is the past (issue 25)
        self.pred_gen_requested = self.predictor.request(self.scenario, sim if self.pred_from_present else None)
        self.views.panels.analysis.show_computing()
        return self.pred_gen_requested

    def _prediction_ready(self, i: it.PredictionReady) -> None:
        if i.gen < self.pred_gen_drawn or i.result.scenario.M != self.scenario.M:
            return
        self.views.show_prediction(i.result, self.view.show["prediction"], i.partial)
        self.pred_gen_drawn = i.gen
        if self._redraw_wait:
            now = time.perf_counter()
            self.redraws.extend(now - t for g, t in self._redraw_wait if g <= i.gen)
            self._redraw_wait = [(g, t) for g, t in self._redraw_wait if g > i.gen]
        if not i.partial:                 # a preview draws the lines; the curve and the kept run wait for all
            self.views.panels.analysis.show_stability(i.radii, i.radii_nu, self.scenario)
            self.pred_result = i.result
            lessoning.run_ready(self, i.result)     # a run check reads this run, never simulates again
            if self.ghost is not None:    # the compared plots show this design's predicted run
                self._dirty.add("plots")
        if self._drag_end is not None and i.gen >= self._drag_end[0]:
            self.latencies.append(time.perf_counter() - self._drag_end[1])
            self._drag_end = None
