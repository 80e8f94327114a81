"""Closed loop: exact unicycle plant, leader with constant (v, omega), the distributed NMPC."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .controller import Controller
from .history import Ring
from .measures import shape_error
from .model import start_headings, unicycle_step, with_leader
from .safety import FilterInfo, SafetyFilter
from .subqp import StepInfo
from .timeline import at_step

if TYPE_CHECKING:
    from .scenario import Scenario


@dataclass
class Result:
    """Time series of one run. K = number of periods simulated; t in s.

    t (K+1,), poses (K+1, M, 3), leader (K+1, 3), z (K+1, M, 3), zL (K+1, 3), e1 (K+1, M),
    e2 (K+1, M, 2), v and omega (K, M) applied over [t_k, t_k+1); rounds, iterations, max_iterations,
    residual, plan_change, relaxed, unsolved, relaxed_rows, dropped_rows, failed (K, 2) per subsystem
    [heading, lateral], each step's StepInfo (counts over all of its exchange rounds); avoided (K, M) and
    slack (K,): the safety filter's (core.safety; zeros without avoidance).
    """
    scenario: Scenario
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
    relaxed_rows: np.ndarray
    dropped_rows: np.ndarray
    failed: np.ndarray
    avoided: np.ndarray       # (K, M) bool: the safety filter changed that follower's speed in that period
    slack: np.ndarray         # (K,) largest separation slack the filter used, m
    stopped: str | None       # why the run stopped early (non-finite or runaway state), else None
    wall_time_s: float
    network: dict | None = None   # imperfect network: Network.stats() plus 'links' (link_rows); None: perfect
    slacked: np.ndarray | None = None   # (K, M) bool: in a cluster whose joint safety QP needed slack that period
    plan_limited: np.ndarray | None = None   # (K, M) bool: of those, planned at a speed limit by the NMPC
    cut_off: np.ndarray | None = None   # (K, M) bool: follower cut off from the leader in that period (core.cutoff)

    @property
    def steps(self) -> int:
        """Periods recorded (K)."""
        return len(self.v)


NUMERICAL_ERRORS = (np.linalg.LinAlgError, FloatingPointError, OverflowError, ZeroDivisionError, ValueError)

_STAT_FIELDS = ("rounds", "iterations", "max_iterations", "residual", "plan_change", "relaxed", "unsolved",
                "relaxed_rows", "dropped_rows", "failed")
_STAT_INDEX = {f: k for k, f in enumerate(_STAT_FIELDS)}
_FLOAT_STATS = ("residual", "plan_change")      # the others are counts


def reset_reason(old, new) -> str | None:
    """Why a running Simulation of scenario ``old`` cannot take ``new`` live (None: it can).

    The one rule for live changes: weights, limits, the pattern, the graph, the leader's twist, the
    scheme, the solver and the duration apply at the next step; the robot count, N, N_u and T change the
    problem's shapes, the transform frame moves z, and start poses only mean something at t = 0.
    """
    if old.M != new.M:
        return "the robot count changed"
    if (old.N, old.Nu, old.T) != (new.N, new.Nu, new.T):
        return "N, N_u or T changed"
    if not np.array_equal(old.origin, new.origin):
        return "the transform frame changed"
    if not (np.array_equal(old.poses, new.poses) and np.array_equal(old.leader_pose, new.leader_pose)):
        return "a start pose changed"
    return None


# The preset fields whose change reset_reason refuses, besides the followers and the start poses
# (editors say so in their hints; a test checks this list against reset_reason).
RESET_FIELDS = ("mpc.T", "mpc.N", "mpc.Nu", "mpc.frame")



def _filter(scenario) -> SafetyFilter | None:
    """The scenario's safety filter, None when its followers do not avoid."""
    spec = scenario.safety
    return SafetyFilter(scenario) if spec is not None and spec.avoid else None


def _stop_failed(c: Controller, v: np.ndarray, omega: np.ndarray, failed: np.ndarray):
    """A failed follower (failed (M,) bool) stands still: v = omega = 0 applied and remembered."""
    v, omega = np.where(failed, 0.0, v), np.where(failed, 0.0, omega)
    c.v_prev, c.omega_prev, c.u2_prev = v, omega, np.where(failed, 0.0, c.u2_prev)
    return v, omega


_STATE_FIELDS = ("poses", "leader", "z", "zL", "e1", "e2", "shape")


class Simulation:
    """One closed-loop run that can be advanced a period at a time (the GUI's worker owns one).

    Live changes: ``reconfigure(scenario)`` takes any scenario that ``reset_reason`` allows at the
    next step. Views read the current state (``poses``, ``leader``, ``errors``, ``inputs``) and the
    record (``history``) through public attributes, never the controller.
    """

    RUNAWAY = 1e6   # m or rad: a state this large is a runaway, the run stops

    def __init__(self, scenario, history: int | None = None):
        """history: keep only the last `history` periods (bounded memory for endless live runs);
        result() then covers that window. None keeps everything."""
        scenario = at_step(scenario, 0)          # a changing scenario starts in its first phase
        self.scenario = scenario
        self.controller = Controller(scenario)
        self.k = 0
        self.leader = scenario.leader_pose.copy()
        self.poses = start_headings(scenario.poses, float(self.leader[2]))
        self.stopped: str | None = None
        cap, grow = (history, False) if history is not None else (scenario.steps + 1, True)
        self._rec = {k: Ring(cap, grow) for k in ("t", *_STATE_FIELDS)}
        # the StepInfo fields in one ring, (F, 2) a step: one append, not one per field
        self._rec.update({k: Ring(max(cap - 1, 1) if history is not None else cap, grow)
                          for k in ("v", "omega", "stats", "slack", "avoided", "slacked", "plan_limited",
                                    "cut_off")})
        self.safety = _filter(scenario)
        self.filter_info = FilterInfo()
        self._whole = history is None           # a whole run keeps the network's per-period log
        self._keep_network_log()
        self._record_state()
        self.wall_time = 0.0

    @property
    def t(self) -> float:
        """Simulated time now, s."""
        return self.k * self.scenario.T

    @property
    def done(self) -> bool:
        """Whether the run is over (its end reached or stopped)."""
        return self.stopped is not None or self.k >= self.scenario.steps

    @property
    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        """The consensus errors now: e1 (M,) rad and e2 (M, 2) [z2, z3 components]."""
        m = self._measured
        return m[2], m[3]

    @property
    def inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """v (M,) m/s and omega (M,) rad/s applied over the last period (zeros before the first)."""
        c = self.controller
        return c.v_prev, c.omega_prev

    def record_nbytes(self) -> int:
        """Bytes the record holds (bounded by its window: ``history`` periods)."""
        return sum(r.nbytes for r in self._rec.values())

    def history(self, name: str) -> np.ndarray:
        """The record kept so far, oldest first, as a read-only view valid until the next step:
        't' (n,) s; 'poses' (n, M, 3); 'leader' (n, 3); 'z' (n, M, 3); 'zL' (n, 3); 'e1' (n, M);
        'e2' (n, M, 2); 'shape' (n,) m (the shape error against the pattern of that time); one sample
        fewer for 'v', 'omega' (n-1, M) and the StepInfo fields ('rounds', 'iterations', ...: (n-1, 2))."""
        k = _STAT_INDEX.get(name)
        if k is not None:
            return self._rec["stats"].view((len(_STAT_FIELDS), 2))[:, k, :]
        M = self.scenario.M
        per_robot = ("v", "omega", "avoided", "slacked", "plan_limited", "cut_off")
        shape = (M,) if name in per_robot else () if name == "slack" else (2,)
        return self._rec[name].view(shape)

    def reconfigure(self, scenario) -> None:
        """Take a changed scenario from the next step on; ValueError if ``reset_reason`` forbids it."""
        old = self.scenario
        scenario = at_step(scenario, self.k)     # the phase of a changing scenario in force now
        why = reset_reason(old, scenario)
        if why is not None:
            raise ValueError(f"{why}: this cannot change during a run; reset it instead")
        self.scenario = scenario
        self.controller.configure(scenario)
        self._keep_network_log()
        self.safety = _filter(scenario)
        if scenario.method != old.method:
            self.controller.y = [None, None]
        self._measured = self.controller.measure(self.poses, self.leader)   # offsets may have changed

    def _record_state(self):
        self._measured = m = self.controller.measure(self.poses, self.leader)
        rec = self._rec
        rec["t"].append(self.t)
        rec["poses"].append(self.poses)
        rec["leader"].append(self.leader)
        rec["z"].append(m[0])
        rec["zL"].append(m[1])
        rec["e1"].append(m[2])
        rec["e2"].append(m[3])
        rec["shape"].append(shape_error(self.poses, self.scenario.offsets))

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
        applied = self.controller.v_prev         # v(k-1) applied: the joint filter's change bound starts there
        try:
            v, omega, info = self.controller.step(self.poses, self.leader, self._measured)
        except NUMERICAL_ERRORS as e:
            # absurd but valid designs (Q/R near 1e21, states near 1e6) break the linear algebra:
            # that is a divergence of the design, reported as such, not a crash of the program
            self.stopped = (f"numerical breakdown at t = {self.t:.2f} s ({type(e).__name__}: {e}); the "
                            "design is numerically ill-posed or diverged")
            return None
        if self.safety is not None:
            c = self.controller
            v, self.filter_info = self.safety.filter(self.poses, self.leader, v, omega, applied)
            if self.filter_info.changed is not None:
                c.apply_speeds(v, self.filter_info.changed)
        if sc.failed is not None:
            v, omega = _stop_failed(self.controller, v, omega, sc.failed)
        P = unicycle_step(with_leader(self.poses, self.leader), with_leader(v, sc.v_L),
                          with_leader(omega, sc.omega_L), sc.T)
        self.poses, self.leader = P[:-1], P[-1]
        self.k += 1
        if sc.timeline is not None and self.k in sc.timeline.change_steps:
            self.reconfigure(sc)                 # the next phase (core.timeline), from t_k on
        rec = self._rec
        rec["v"].append(v)
        rec["omega"].append(omega)
        rec["stats"].append([getattr(info, f) for f in _STAT_FIELDS])
        fi = self.filter_info
        rec["slack"].append(fi.slack)
        rec["avoided"].append(np.zeros(sc.M, bool) if fi.changed is None else fi.changed)
        rec["slacked"].append(np.zeros(sc.M, bool) if fi.slacked is None else fi.slacked)
        rec["plan_limited"].append(np.zeros(sc.M, bool) if fi.plan_limited is None else fi.plan_limited)
        rec["cut_off"].append(self.controller.cutoff.cut)
        self._record_state()
        self.wall_time += time.perf_counter() - t0
        spread = float(np.abs(self.poses - self.leader).max())     # NaN propagates into the test below
        if not np.isfinite(spread) or not np.isfinite(v).all():
            self.stopped = f"non-finite state at t = {self.t:.2f} s: the design diverged"
        elif spread > self.RUNAWAY:
            self.stopped = f"a robot ran away beyond {self.RUNAWAY:g} m at t = {self.t:.2f} s: the design diverged"
        return info

    def run(self, progress=None) -> Result:
        """Run to the end; progress(k, steps) is called after each period if given."""
        n = self.scenario.steps
        with np.errstate(all="ignore"):
            while not self.done:
                self._step()
                if progress is not None:
                    progress(self.k, n)
        return self.result()

    def result(self) -> Result:
        """The record kept so far as a Result (copies)."""
        M = self.scenario.M

        def h(name):
            return self.history(name).copy()

        return Result(
            scenario=self.scenario, t=h("t"), poses=h("poses"), leader=h("leader"), z=h("z"), zL=h("zL"),
            e1=h("e1"), e2=h("e2"), v=h("v").reshape(-1, M), omega=h("omega").reshape(-1, M),
            **{f: h(f).reshape(-1, 2).astype(float if f in _FLOAT_STATS else np.int64) for f in _STAT_FIELDS},
            avoided=h("avoided").reshape(-1, M).astype(bool), slack=h("slack"),
            stopped=self.stopped, wall_time_s=self.wall_time, network=self.network_report(),
            slacked=h("slacked").reshape(-1, M).astype(bool),
            plan_limited=h("plan_limited").reshape(-1, M).astype(bool),
            cut_off=h("cut_off").reshape(-1, M).astype(bool),
        )

    # -- imperfect network (core.network; None when every message arrives at once) -------------------
    @property
    def network(self):
        """The run's core.network.Network (read only: links src/dst, last_delivered, spanning_tree), or None."""
        return self.controller.net

    @property
    def cut_off_now(self) -> np.ndarray:
        """(M,) bool: the followers cut off from the leader in the last period (core.cutoff; all False at t = 0)."""
        return self.controller.cutoff.cut

    def cut_off_status(self) -> dict | None:
        """The followers cut off from the leader now and since when, over the record kept
        (core.living.cut_off_status: {"followers", "since", "steps", "text"}), or None: nobody ever was."""
        from .living import cut_off_status
        return cut_off_status(self.history("t"), self.history("cut_off"))

    def _keep_network_log(self) -> None:
        net = self.controller.net
        if net is not None:
            net.keep_log = self._whole

    def network_report(self) -> dict | None:
        """The network's counts so far (Network.stats) with the per-link rows under 'links' and the
        per-period log under 'log' (core.network.message_rows; empty for a windowed run), or None."""
        net = self.controller.net
        return None if net is None else {**net.stats(), "links": net.link_rows(), "log": list(net.log)}


def simulate(scenario, duration: float | None = None, progress=None) -> Result:
    """Run a scenario to its end (or to ``duration`` s) and return the time series."""
    if duration is not None:
        scenario = scenario.with_preset_changes(duration=duration)
    return Simulation(scenario).run(progress)
