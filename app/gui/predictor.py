"""The predicted run: the whole run re-simulated in the background after each design change, and the
heading loop's spectral radius against R (the stability curve) for the same design.

Only the newest request counts: a newer request cancels the one being computed (checked after every
period), and each finished run is handed to ``deliver`` with its generation number; the session's
worker draws it (no viser here).

Where the work runs: in the session's own predictor thread, or, when the server gives a
``PredictionPool``, in worker processes shared by every session of the server process (issue 11), so
that re-simulating a dragged design does not hold the interpreter lock the server's event loop needs.
A session has at most one run in flight there; while it runs, newer requests only replace the one
waiting, and the running one stops at its next period because its generation is no longer the
session's newest (a number in shared memory that the worker process reads).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from functools import partial
from typing import Any

import numpy as np

import core
from core import Result, Scenario, Simulation
from core.analysis import Analysis, _loop_key, analyze, radius_sweep
from core.present import from_present, run_on

from . import orphans

SWEEP_R = np.logspace(0, 5, 41)      # R values of the stability curve
PREVIEW_S = 30.0                    # s of a long run predicted first (and drawn) while the whole run follows
WORKER_NICE, PREVIEW_NICE = 10, 5   # the workers give way to the server process that draws the pages
SWEEP_MAX_FOLLOWERS = 30            # beyond, one curve costs seconds: not drawn
POOL_SLOTS = 4096                   # sessions a pool tells apart (a slot per live session, reused)
FIRST_S = 1.0                       # s of a prediction from the present computed and sent first (issue 25)
CURVES_KEPT = 16                    # heading loops whose stability curves a session keeps

Prediction = tuple[Result, "np.ndarray | None", "np.ndarray | None"]


class _Cancelled(Exception):
    pass


def predict(sc: Scenario, stale: Callable[[], bool], sweeps: bool = True, present: Simulation | None = None,
            steps: int | None = None) -> Prediction | None:
    """The whole run of sc and (sweeps) its stability curves (radius at each SWEEP_R and at each N_u in 1..N;
    None with more than SWEEP_MAX_FOLLOWERS followers); None if stale() turned true on the way.
    present: the live run now (its scenario is sc): the run is predicted from its time and state on, at most
    steps periods of it (None: to the end); the record before it is the past (core.present)."""
    def progress(k: int, n: int) -> None:
        if stale():
            raise _Cancelled()
    try:
        if present is None:
            res = core.simulate(sc, progress=progress)
        else:
            res = run_on(from_present(present), steps, progress)
        radii = radii_nu = None
        if sweeps and sc.M <= SWEEP_MAX_FOLLOWERS:
            radii = radius_sweep(sc, SWEEP_R, cancelled=stale)
            radii_nu = radius_sweep(sc, np.arange(1, sc.N + 1), stale, "Nu")
    except _Cancelled:
        return None
    return None if stale() else (res, radii, radii_nu)


# ------------------------------------------------------------------ in a worker process

_LATEST: Any = None        # the pool's shared array of each slot's newest generation, in a worker process


def _init_worker(latest: Any, owner: int, owner_started: float | None, forked: bool, nice: int = 0) -> None:
    """A pool worker starts: it ends with its owner (the server process of the pool, started at
    owner_started) even when that one is killed outright, and (forked: a child of the forkserver, whose main
    thread lives as long as it does) with the forkserver (app.gui.orphans). Ctrl-C in a terminal reaches
    the whole process group: the workers ignore it, their owner stops them."""
    global _LATEST
    _LATEST = latest
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if forked:
        orphans.die_with_parent(signal.SIGKILL)
    try:
        os.nice(nice)
    except OSError:
        pass
    orphans.watch_owner(owner, owner_started)


def _predict_in_worker(slot: int, gen: int, sc: Scenario, sweeps: bool = True, present: Simulation | None = None,
                       steps: int | None = None) -> Prediction | None:
    return predict(sc, lambda: _LATEST[slot] != gen, sweeps, present, steps)


def preview_of(sc: Scenario) -> Scenario | None:
    """The first PREVIEW_S s of a run much longer than that (predicted first, so that a long run's thin lines
    answer an edit at once), else None."""
    return sc.with_preset_changes(duration=PREVIEW_S) if sc.duration > 1.5 * PREVIEW_S else None


class PredictionPool:
    """Worker processes that compute predictions for every session of one server process."""

    def __init__(self, workers: int | None = None):
        """workers: processes (None: one per core but one, at least 1, at most 4)."""
        n = workers if workers is not None else max(1, min(4, (os.cpu_count() or 2) - 1))
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("forkserver" if "forkserver" in methods else "spawn")
        if "forkserver" in methods:
            ctx.set_forkserver_preload(["core", "app.gui.predictor", "app.gui.forkserver_exit"])
        self.workers = n
        self.closed = False               # close() called: the server is stopping
        self._latest = ctx.RawArray("q", POOL_SLOTS)
        self._free = list(range(POOL_SLOTS - 1, -1, -1))
        self._lock = threading.Lock()
        owner = (os.getpid(), orphans.started_at(os.getpid()), "forkserver" in methods)
        self._ex = ProcessPoolExecutor(n, mp_context=ctx, initializer=_init_worker,
                                      initargs=(self._latest, *owner, WORKER_NICE))
        # previews of long runs in a worker of their own, so that they never wait behind whole runs
        self._quick = ProcessPoolExecutor(1, mp_context=ctx, initializer=_init_worker,
                                          initargs=(self._latest, *owner, PREVIEW_NICE))

    def slot(self) -> int | None:
        """A slot for a new session (None: all taken; that session predicts in its own thread)."""
        with self._lock:
            return self._free.pop() if self._free else None

    def release(self, slot: int) -> None:
        """The session closed: its running prediction stops and the slot is free again."""
        self._latest[slot] = -1
        with self._lock:
            self._free.append(slot)

    def mark(self, slot: int, gen: int) -> None:
        """gen is the slot's newest request: any older one still running stops at its next period."""
        self._latest[slot] = gen

    def run(self, slot: int, gen: int, sc: Scenario, sweeps: bool = True,
            present: Simulation | None = None) -> Prediction | None:
        """Compute gen's prediction in a worker process and wait for it (None: a newer request came); sweeps,
        present: as predict's."""
        return self._ex.submit(_predict_in_worker, slot, gen, sc, sweeps, present).result()

    def preview(self, slot: int, gen: int, sc: Scenario, present: Simulation | None = None,
                steps: int | None = None) -> Prediction | None:
        """Predict sc (a preview_of: short, no stability curves; or steps periods from the present) in the
        previews' worker and wait for it."""
        return self._quick.submit(_predict_in_worker, slot, gen, sc, False, present, steps).result()

    def analyze(self, sc: Scenario, done: Callable[[Analysis | None, BaseException | None], None]) -> None:
        """core.analysis.analyze(sc) in a worker process; done(analysis, None) or done(None, error) is called
        from the pool's thread when it is ready."""
        def finished(f: Future) -> None:
            try:
                done(f.result(), None)
            except Exception as e:
                done(None, e)
        self._ex.submit(analyze, sc).add_done_callback(finished)

    def warm(self, sc: Scenario) -> None:
        """Start the workers and load the compiled kernels there now (a short run), not at the first edit."""
        short = sc.with_preset_changes(duration=3 * sc.T)
        futures = [self._ex.submit(_predict_in_worker, 0, 0, short) for _ in range(self.workers)]
        for f in [*futures, self._quick.submit(_predict_in_worker, 0, 0, short, False)]:
            f.result()

    def close(self) -> None:
        """Stop the workers now (running predictions are dropped; nothing in a worker needs saving)."""
        self.closed = True
        for i in range(POOL_SLOTS):
            self._latest[i] = -1
        for ex in (self._ex, self._quick):
            procs = list((getattr(ex, "_processes", None) or {}).values())    # before shutdown forgets them
            ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                if p.is_alive():
                    p.terminate()


class Predictor:
    """One background thread per session; ``request`` returns the generation number of the request."""

    def __init__(self, deliver: Callable[[int, Result, np.ndarray | None, np.ndarray | None, bool], None],
                 fail: Callable[[int, BaseException], None],
                 name: str = "predict", pool: PredictionPool | None = None):
        """deliver(gen, result, radii, radii_nu, partial) a finished run, the radius at each SWEEP_R and at each
        N_u in 1..N (None: too many robots); partial: the first PREVIEW_S s of a long run, or the first FIRST_S
        s from the present (the preview comes first, the whole run after);
        fail(gen, error) a run that raised (both called from this thread);
        pool: worker processes to compute in (None: this thread)."""
        self._deliver = deliver
        self._fail = fail
        self._cv = threading.Condition()
        self._pending: tuple[int, Scenario, Simulation | None] | None = None
        self._gen = 0
        self._closed = False
        self._pool = pool
        self._slot = pool.slot() if pool is not None else None
        # the stability curves of the last CURVES_KEPT heading loops (core.analysis._loop_key), newest last: a
        # slot or a start-pose drag reuses them, and so does a setting switched back (a scheme toggled, an undo)
        self._curves: OrderedDict[tuple, tuple[np.ndarray | None, np.ndarray | None]] = OrderedDict()
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    @property
    def pool(self) -> PredictionPool | None:
        """The worker processes this predictor computes in (None: its own thread)."""
        return self._pool

    def request(self, scenario: Scenario, present: Simulation | None = None) -> int:
        """Predict this scenario's run; cancels any older request. present: the live run now, whose scenario is
        this one (its state is copied at once): predicted from its time and state on (core.present)."""
        snap = None if present is None else from_present(present)
        with self._cv:
            self._gen += 1
            self._pending = (self._gen, scenario, snap)
            if self._pool is not None and self._slot is not None:
                self._pool.mark(self._slot, self._gen)
            self._cv.notify()
            return self._gen

    def close(self) -> None:
        """End the thread; a run being computed is dropped."""
        with self._cv:
            self._closed = True
            self._gen += 1
            if self._pool is not None and self._slot is not None:
                self._pool.release(self._slot)
                self._slot = None
            self._cv.notify()

    def _stale(self, gen: int) -> bool:
        return self._gen != gen or self._closed

    def _run(self) -> None:
        while True:
            with self._cv:
                while self._pending is None and not self._closed:
                    self._cv.wait()
                if self._closed or self._pending is None:
                    return
                gen, sc, present = self._pending
                self._pending = None
                slot = self._slot
            key = _loop_key(sc)
            known = key in self._curves
            try:
                out = self._compute(gen, sc, present, slot, not known)
            except Exception as e:   # a failed prediction never ends the session
                if not self._stale(gen):
                    self._fail(gen, e)
                continue
            if out is None or self._stale(gen):
                continue
            if known:
                self._curves.move_to_end(key)
                out = (out[0], *self._curves[key])
            else:
                self._curves[key] = (out[1], out[2])
                if len(self._curves) > CURVES_KEPT:
                    self._curves.popitem(last=False)
            self._deliver(gen, *out, False)

    def _first(self, gen: int, sc: Scenario, present: Simulation | None, slot: int | None) -> Prediction | None:
        """The part of gen's run drawn first: FIRST_S s from the present, or a long run's first PREVIEW_S s."""
        if present is not None:
            steps = max(1, round(FIRST_S / sc.T))
            if present.k + steps >= sc.steps:
                return None
            if self._pool is not None and slot is not None:
                return self._pool.preview(slot, gen, sc, present, steps)
            return predict(sc, partial(self._stale, gen), False, present, steps)
        short = preview_of(sc)
        if short is None or self._pool is None or slot is None:
            return None
        return self._pool.preview(slot, gen, short)

    def _compute(self, gen: int, sc: Scenario, present: Simulation | None, slot: int | None,
                 sweeps: bool) -> Prediction | None:
        """gen's preview (delivered here) then its whole prediction (returned; None: stale)."""
        if self._pool is not None and slot is not None:
            try:
                first = self._first(gen, sc, present, slot)
                if first is not None and not self._stale(gen):
                    self._deliver(gen, first[0], None, None, True)
                return self._pool.run(slot, gen, sc, sweeps, present)
            except BrokenProcessPool:      # a worker died (killed, out of memory): go on in this thread
                self._pool = None
        first = self._first(gen, sc, present, None)
        if first is not None and not self._stale(gen):
            self._deliver(gen, first[0], None, None, True)
        return predict(sc, partial(self._stale, gen), sweeps, present)
