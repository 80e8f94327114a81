"""Sections 1 and 2: the paper's whole run (schemes x solvers; the network off and on is in .network) and the scaling
of a closed-loop step with the number of followers; the capture of one step's QP batch for section 3."""
from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

import core
from app.paths import default_preset
from core.controller import Controller
from core.metrics import summarize
from core.subqp import SubSolver

from .measure import PRESETS, _median_time, _run


def paper_runs(repeats):
    """Section 1: the paper's 30 s run per scheme x solver; rows with wall time in s, per step in ms."""
    base = core.load_preset(default_preset())
    rows = []
    cases: list[tuple[str, dict[str, Any], str, str]] = [
             ("exchange", {}, "gpnn", "auto"), ("exchange", {}, "gpnn", "numpy"), ("exchange", {}, "exact", "auto"),
             ("hold R=1000", {"coordination": {"scheme": "hold"}, "mpc": {"R": 1000.0}}, "gpnn", "auto"),
             ("hold R=1000", {"coordination": {"scheme": "hold"}, "mpc": {"R": 1000.0}}, "gpnn", "numpy"),
             ("hold R=1000", {"coordination": {"scheme": "hold"}, "mpc": {"R": 1000.0}}, "exact", "auto")]
    _run(base.with_preset_changes(duration=0.3))          # compile the kernel outside the timings
    for label, ch, method, backend in cases:
        sc = base.with_preset_changes(**ch, solver={"method": method})
        reps = repeats if method == "gpnn" and backend == "auto" else max(1, min(repeats, 3))
        t, r = _median_time(lambda sc=sc, backend=backend: _run(sc, backend), reps)   # called at once, in the loop
        s = summarize(r)
        rows.append({
            "case": label,
            "solver": method if method == "exact" else
            f"gpnn ({'compiled' if backend == 'auto' else 'numpy'})",
            "wall_s": t, "per_step_ms": 1e3 * t / r.steps,
            "gpnn_iterations_per_step": (r.iterations.sum() / r.steps) if method == "gpnn" else None,
            "rounds_per_step": [float(x) for x in r.rounds.mean(axis=0)],
            "shape_error_m": s["final"]["shape_error"], "converged": s["converged"],
        })
    return rows


def scaling(steps, sizes, orders=("jacobi", "topological")):
    """Section 2: median closed-loop step time in ms for the swarm-{tree,chain}-M presets, M in sizes, per
    coordination order (the Jacobi rounds and the topological pass of core.topo, side by side)."""
    rows = []
    for graph in ("tree", "chain"):
        for M in sizes:
            path = PRESETS / f"swarm-{graph}-{M}.json"
            if not path.exists():
                continue
            base = core.load_preset(path)
            for order in orders:
                sc = base.with_preset_changes(coordination={"order": order})
                slow = M >= 1000 and graph == "chain" and order == "jacobi"    # 200 rounds a step
                rows.append({"graph": graph, "M": M, "order": order, **_time_steps(sc, max(2, steps // 5)
                                                                                  if slow else steps)})
    return rows


def _time_steps(sc, n):
    """The median of n closed-loop steps (after a first, untimed one) and what the rounds did."""
    sim = core.Simulation(sc)
    sim.step()                      # first step (start-up, kernel warm) not timed
    times, rounds, change = [], [], 0.0
    for _ in range(n):
        t0 = time.perf_counter()
        info = sim.step()
        times.append(time.perf_counter() - t0)
        assert info is not None, "the run ended before the timed steps"
        rounds.append(info.rounds)
        change = max(change, *info.plan_change)
    med = statistics.median(times)
    return {"steps_timed": n, "step_ms": 1e3 * med, "real_time_factor": sc.T / med,
            "rounds_per_step": [float(x) for x in np.mean(rounds, axis=0)],
            "consistent": change < sc.coord_tol, "last_plan_change": change}


def _capture(step, backend, method, record):
    """Run the paper case to period `step` and call record(solver, args) at every call of
    SubSolver.<method> on the lateral subsystem during that period."""
    sc = core.load_preset(default_preset())
    sim = core.Simulation(sc)
    sim.controller = Controller(sc, backend=backend)
    orig = getattr(SubSolver, method)

    def spy(self, *args):
        if sim.k == step and self.sub.S.shape[1] == 2 * sc.N:
            record(self, args)
        return orig(self, *args)

    setattr(SubSolver, method, spy)
    try:
        while sim.k <= step:
            sim.step()
    finally:
        setattr(SubSolver, method, orig)
    return sc


def capture_step_batch(step=5):
    """The lateral QP batch of every exchange round of one step of the paper run, with each round's
    warm start (the duals the closed loop had before that round)."""
    calls = []
    sc = _capture(step, "numpy", "solve", lambda s, a: calls.append(
        (s.sub, a[0].copy(), None if s.y is None else s.y * s.f.d)))
    return sc, calls


def capture_kernel_call(step):
    """The compiled lateral coordination call of one step (all its rounds), to be re-run."""
    got = []
    _capture(step, "numba", "coordinate", lambda s, a: got.append(
        (s, tuple(x.copy() if isinstance(x, np.ndarray) else x for x in a), s.y.copy())))
    solver, args, y = got[0]
    solver.y = y
    return solver, args
