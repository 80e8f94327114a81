"""The predicted run: the whole run re-simulated in the background after each design change, and the
heading loop's spectral radius against R (the stability curve) for the same design.

Only the newest request counts: a newer request cancels the one being computed (checked after every
period), and each finished run is handed to ``deliver`` with its generation number; the session's
worker draws it (no viser here).
"""
from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

import core
from core import Result, Scenario
from core.analysis import radius_sweep

SWEEP_R = np.logspace(0, 5, 41)      # R values of the stability curve
SWEEP_MAX_FOLLOWERS = 30            # beyond, one curve costs seconds: not drawn


class _Cancelled(Exception):
    pass


class Predictor:
    """One background thread per session; ``request`` returns the generation number of the request."""

    def __init__(self, deliver: Callable[[int, Result, np.ndarray | None, np.ndarray | None], None],
                 fail: Callable[[int, BaseException], None],
                 name: str = "predict"):
        """deliver(gen, result, radii, radii_nu) a finished run, the radius at each SWEEP_R and at each N_u in
        1..N (None: too many robots);
        fail(gen, error) a run that raised (both called from this thread)."""
        self._deliver = deliver
        self._fail = fail
        self._cv = threading.Condition()
        self._pending: tuple[int, Scenario] | None = None
        self._gen = 0
        self._closed = False
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    def request(self, scenario: Scenario) -> int:
        """Predict this scenario's run; cancels any older request."""
        with self._cv:
            self._gen += 1
            self._pending = (self._gen, scenario)
            self._cv.notify()
            return self._gen

    def close(self) -> None:
        """End the thread; a run being computed is dropped."""
        with self._cv:
            self._closed = True
            self._gen += 1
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
                gen, sc = self._pending
                self._pending = None

            def progress(k: int, n: int, gen: int = gen) -> None:
                if self._stale(gen):
                    raise _Cancelled()
            try:
                res = core.simulate(sc, progress=progress)
                radii = radii_nu = None
                if sc.M <= SWEEP_MAX_FOLLOWERS:
                    radii = radius_sweep(sc, SWEEP_R, cancelled=lambda gen=gen: self._stale(gen))
                    radii_nu = radius_sweep(sc, np.arange(1, sc.N + 1), lambda gen=gen: self._stale(gen), "Nu")
            except _Cancelled:
                continue
            except Exception as e:   # a failed prediction never ends the session
                self._fail(gen, e)
                continue
            if not self._stale(gen):
                self._deliver(gen, res, radii, radii_nu)
