"""Closed loop: exact unicycle plant, leader with constant (v, omega), the distributed NMPC."""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from .controller import Controller, StepInfo
from .model import unicycle_step, with_leader


@dataclass
class Result:
    """Time series of one run. K = number of periods simulated; t in s.

    t (K+1,), poses (K+1, M, 3), leader (K+1, 3), z (K+1, M, 3), zL (K+1, 3), e1 (K+1, M),
    e2 (K+1, M, 2), v and omega (K, M) applied over [t_k, t_k+1); rounds, iterations, max_iterations,
    residual, plan_change, relaxed, unsolved (K, 2) per subsystem [heading, lateral].
    """
    scenario: object
    t: np.ndarray
    poses: np.ndarray
    leader: np.ndarray
    z: np.ndarray
    zL: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    rounds: np.ndarray
    iterations: np.ndarray
    max_iterations: np.ndarray
    residual: np.ndarray
    plan_change: np.ndarray
    relaxed: np.ndarray
    unsolved: np.ndarray
    stopped: str | None       # why the run stopped early (non-finite or runaway state), else None
    wall_time_s: float

    @property
    def steps(self) -> int:
        return len(self.v)


NUMERICAL_ERRORS = (np.linalg.LinAlgError, FloatingPointError, OverflowError, ZeroDivisionError, ValueError)

_STAT_FIELDS = ("rounds", "iterations", "max_iterations", "residual", "plan_change", "relaxed", "unsolved")


class Simulation:
    """One closed-loop run that can be advanced a period at a time (the GUI's worker owns one).

    Live changes: ``reconfigure(scenario)`` takes a scenario with the same robot count, N, N_u and T
    (weights, limits, pattern, leader twist, scheme, solver) at the next step.
    """

    RUNAWAY = 1e6   # m or rad: a state this large is a runaway, the run stops

    def __init__(self, scenario, history: int | None = None):
        """history: keep only the last `history` periods (bounded memory for endless live runs);
        result() then covers that window. None keeps everything."""
        self.scenario = scenario
        self.controller = Controller(scenario)
        self.k = 0
        self.poses = scenario.poses.copy()
        self.leader = scenario.leader_pose.copy()
        self.stopped: str | None = None
        self._rec = {k: deque(maxlen=history) for k in ("poses", "leader", "z", "zL", "e1", "e2")}
        self._rec.update({k: deque(maxlen=None if history is None else max(history - 1, 0))
                          for k in ("v", "omega", *_STAT_FIELDS)})
        self._t = deque(maxlen=history)
        self._record_state()
        self.wall_time = 0.0

    @property
    def t(self) -> float:
        return self.k * self.scenario.T

    @property
    def done(self) -> bool:
        return self.stopped is not None or self.k >= self.scenario.steps

    def reconfigure(self, scenario) -> None:
        old = self.scenario
        if (scenario.M, scenario.N, scenario.Nu, scenario.T) != (old.M, old.N, old.Nu, old.T):
            raise ValueError("robot count, N, N_u and T cannot change during a run; reset it instead")
        self.scenario = scenario
        self.controller.configure(scenario)
        if scenario.method != old.method:
            self.controller.y = [None, None]
        self._measured = self.controller.measure(self.poses, self.leader)   # offsets may have changed

    def _record_state(self):
        self._measured = m = self.controller.measure(self.poses, self.leader)
        rec = self._rec
        rec["poses"].append(self.poses)      # the engine never modifies these arrays in place
        rec["leader"].append(self.leader)
        rec["z"].append(m[0])
        rec["zL"].append(m[1])
        rec["e1"].append(m[2])
        rec["e2"].append(m[3])
        self._t.append(self.t)

    def step(self) -> StepInfo | None:
        """Advance one period; returns its StepInfo, or None when the run is over."""
        with np.errstate(all="ignore"):
            return self._step()

    def _step(self) -> StepInfo | None:
        # floating-point warnings off (set by the caller): overflow is detected below and reported
        if self.done:
            return None
        sc = self.scenario
        t0 = time.perf_counter()
        try:
            v, omega, info = self.controller.step(self.poses, self.leader, self._measured)
        except NUMERICAL_ERRORS as e:
            # absurd but valid designs (Q/R near 1e21, states near 1e6) break the linear algebra:
            # that is a divergence of the design, reported as such, not a crash of the program
            self.stopped = (f"numerical breakdown at t = {self.t:.2f} s ({type(e).__name__}: {e}); the "
                            "design is numerically ill-posed or diverged")
            return None
        P = unicycle_step(with_leader(self.poses, self.leader), with_leader(v, sc.v_L),
                          with_leader(omega, sc.omega_L), sc.T)
        self.poses, self.leader = P[:-1], P[-1]
        self.k += 1
        rec = self._rec
        rec["v"].append(v)
        rec["omega"].append(omega)
        for f in _STAT_FIELDS:
            rec[f].append(getattr(info, f))
        self._record_state()
        self.wall_time += time.perf_counter() - t0
        spread = float(np.abs(self.poses - self.leader).max())     # NaN propagates into the test below
        if not np.isfinite(spread) or not np.isfinite(v).all():
            self.stopped = f"non-finite state at t = {self.t:.2f} s: the design diverged"
        elif spread > self.RUNAWAY:
            self.stopped = f"a robot ran away beyond {self.RUNAWAY:g} m at t = {self.t:.2f} s: the design diverged"
        return info

    def run(self, progress=None) -> "Result":
        """Run to the end; progress(k, steps) is called after each period if given."""
        n = self.scenario.steps
        with np.errstate(all="ignore"):
            while not self.done:
                self._step()
                if progress is not None:
                    progress(self.k, n)
        return self.result()

    def result(self) -> Result:
        rec = self._rec
        K = len(rec["v"])
        M = self.scenario.M

        def stack(name, shape):
            return np.array(rec[name]) if rec[name] else np.zeros((0,) + shape)

        return Result(
            scenario=self.scenario, t=np.array(self._t),
            poses=np.array(rec["poses"]), leader=np.array(rec["leader"]), z=np.array(rec["z"]),
            zL=np.array(rec["zL"]), e1=np.array(rec["e1"]), e2=np.array(rec["e2"]),
            v=stack("v", (M,)), omega=stack("omega", (M,)),
            **{f: stack(f, (2,)) for f in _STAT_FIELDS},
            stopped=self.stopped, wall_time_s=self.wall_time,
        ) if K >= 0 else None


def simulate(scenario, duration: float | None = None, progress=None) -> Result:
    """Run a scenario to its end (or to ``duration`` s) and return the time series."""
    if duration is not None:
        scenario = scenario.with_preset_changes(duration=duration)
    return Simulation(scenario).run(progress)
