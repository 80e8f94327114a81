"""formation-designer bench: everything measured in one run, so that ratios hold on a shared machine.

Each figure is the median of several repeats. Sections:
 1. the paper's preset, whole 30 s run: schemes x solvers (and the numpy reference of the kernel), and over
    an imperfect network (whose coordination rounds run in the numpy loop: docs/NETWORK.md);
 2. scaling: M = 5, 20, 100, 1000 on a binary tree and a directed chain, time per closed-loop step;
 3. one step's QP batch from a real run, solved by our GPNN (warm, cold), our batched exact
    enumeration, DAQP once per QP and OSQP (set up once, then updated) at default and 1e-6 tolerance;
 4. a sweep of 32 paper-case runs (16 values of R x hold/exchange, 30 s each; 8 with --quick), one
    after another in this process versus on a local Dask cluster of one worker process per core.
 5. what avoiding contacts costs (core.safety): the paper's run with bodies and an obstacle, and the
    binary tree of M followers (slots 0.3 m apart, radius 0.1 m), per step, against the same run without.

`bench --classroom N[,N...] [--processes K] [--seconds S]` instead measures a classroom (app.classroom):
a server with K processes and N browserless protocol clients, each its own session, playing, clicking,
editing and some dragging, histories filled first; one table, the issue's targets beside the figures.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from typing import Any

import numpy as np

import core
from app.paths import default_preset, presets_dir
from core.controller import Controller
from core.metrics import summarize
from core.solvers import gpnn_factor, gpnn_solve, solve_enumerate
from core.subqp import SubSolver

from .arg_types import number, whole_list

PRESETS = presets_dir()


def _median_time(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _run(sc, backend="auto"):
    sim = core.Simulation(sc)
    sim.controller = Controller(sc, backend=backend)
    return sim.run()


def paper_runs(repeats):
    """Section 1: the paper's 30 s run per scheme x solver; rows with wall time in s, per step in ms."""
    base = core.load_preset(default_preset())
    rows = []
    cases: list[tuple[str, dict[str, Any], str, str]] = [
             ("exchange", {}, "gpnn", "auto"), ("exchange", {}, "gpnn", "numpy"), ("exchange", {}, "exact", "auto"),
             ("hold R=1000", {"coordination": {"scheme": "hold"}, "mpc": {"R": 1000.0}}, "gpnn", "auto"),
             ("hold R=1000", {"coordination": {"scheme": "hold"}, "mpc": {"R": 1000.0}}, "gpnn", "numpy"),
             ("hold R=1000", {"coordination": {"scheme": "hold"}, "mpc": {"R": 1000.0}}, "exact", "auto"),
             # an active network section runs the coordination rounds in the numpy loop (docs/NETWORK.md)
             ("exchange, network: all delivered", {"network": {"range": 1e5}}, "gpnn", "auto"),
             ("exchange, network: loss 0.3", {"network": {"loss": 0.3, "seed": 7}}, "gpnn", "auto")]
    _run(base.with_preset_changes(duration=0.3))          # compile the kernel outside the timings
    for label, ch, method, backend in cases:
        sc = base.with_preset_changes(**ch, solver={"method": method})
        reps = repeats if method == "gpnn" and backend == "auto" else max(1, min(repeats, 3))
        t, r = _median_time(lambda sc=sc, backend=backend: _run(sc, backend), reps)   # called at once, in the loop
        s = summarize(r)
        rows.append({
            "case": label,
            "solver": method if method == "exact" else
            f"gpnn ({'compiled' if backend == 'auto' and 'network' not in ch else 'numpy'})",
            "wall_s": t, "per_step_ms": 1e3 * t / r.steps,
            "gpnn_iterations_per_step": (r.iterations.sum() / r.steps) if method == "gpnn" else None,
            "rounds_per_step": [float(x) for x in r.rounds.mean(axis=0)],
            "shape_error_m": s["final"]["shape_error"], "converged": s["converged"],
        })
    return rows


def scaling(steps, sizes):
    """Section 2: median closed-loop step time in ms for the swarm-{tree,chain}-M presets, M in sizes."""
    rows = []
    for graph in ("tree", "chain"):
        for M in sizes:
            path = PRESETS / f"swarm-{graph}-{M}.json"
            if not path.exists():
                continue
            sc = core.load_preset(path)
            sim = core.Simulation(sc)
            sim.step()                      # first step (start-up, kernel warm) not timed
            n = steps if M < 1000 or graph == "tree" else max(2, steps // 5)
            times, rounds, change = [], [], 0.0
            for _ in range(n):
                t0 = time.perf_counter()
                info = sim.step()
                times.append(time.perf_counter() - t0)
                assert info is not None, "the run ended before the timed steps"
                rounds.append(info.rounds)
                change = max(change, *info.plan_change)
            rows.append({"graph": graph, "M": M, "steps_timed": n, "step_ms": 1e3 * statistics.median(times),
                         "real_time_factor": sc.T / statistics.median(times),
                         "rounds_per_step": [float(x) for x in np.mean(rounds, axis=0)],
                         "consistent": change < sc.coord_tol, "last_plan_change": change})
    return rows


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


OSQP_MISSING = "(OSQP rows skipped: osqp is not installed; pip install -e '.[bench]' adds them)"


def qp_batch(repeats, step):
    """Section 3: one step's lateral QP batch by each solver; (rows with us per QP and max error, meta)."""
    import daqp
    import scipy.sparse as sp
    try:
        import osqp
    except ImportError:        # an optional solver (the 'bench' extra): its rows are left out, with a note
        osqp = None

    from core import kernels

    sc, calls = capture_step_batch(step)
    qps = [sub.qp(ef) for sub, ef, _ in calls]
    warm = [y for _, _, y in calls]
    n_qp = sum(q.batch for q in qps)
    ref = [solve_enumerate(q) for q in qps]
    ex_x = np.concatenate([s.x for s in ref])
    active = float(np.mean(np.concatenate([(np.abs(s.y) > 1e-9).any(1) for s in ref])))
    rows = []

    def record(name, fn, reps=repeats):
        t, xs = _median_time(fn, reps)
        err = float(np.abs(np.concatenate(xs) - ex_x).max())
        rows.append({"solver": name, "us_per_qp": 1e6 * t / n_qp, "max_error": err})

    facs = [gpnn_factor(q.H, q.A) for q in qps]     # once per step in the closed loop (shared by rounds)

    def gpnn(warm_start):
        return [gpnn_solve(f, q.r, q.l, q.h, y if warm_start else None, sc.solver_tol, sc.max_iter)[0]
                for f, q, y in zip(facs, qps, warm, strict=True)]
    record("GPNN batched, warm (closed loop)", lambda: gpnn(True))
    record("GPNN batched, cold", lambda: gpnn(False))
    if kernels.HAVE_NUMBA:
        solver, args = capture_kernel_call(step)
        y0 = solver.y.copy()

        def kernel():
            solver.y = y0.copy()
            return [solver.coordinate(*args)[0]]
        t, xs = _median_time(kernel, repeats)
        rows.append({"solver": "GPNN compiled kernel, warm (closed loop: all rounds in one call)",
                     "us_per_qp": 1e6 * t / n_qp, "max_error": float(np.abs(xs[0] - ref[-1].x).max())})
    stacked = type(qps[0])(*(np.concatenate([getattr(q, k) for q in qps]) for k in ("H", "r", "A", "l", "h")))
    record("exact batched (enumeration, all rounds in one batch)", lambda: [solve_enumerate(stacked).x])

    def daqp_each():
        out = []
        sense = np.zeros(qps[0].A.shape[1], dtype=np.int32)
        for q in qps:
            x = np.empty_like(q.r)
            for b in range(q.batch):
                x[b] = daqp.solve(q.H[b], q.r[b], q.A[b], np.minimum(q.h[b], 1e30), np.maximum(q.l[b], -1e30),
                                  sense.copy())[0]
            out.append(x)
        return out
    record("DAQP, once per QP", daqp_each)

    def osqp_solver(eps):
        # one OSQP object per robot, set up once; each QP is an update of q, l, u (and P, A values)
        M = qps[0].batch
        solvers = []
        for b in range(M):
            s = osqp.OSQP()
            s.setup(P=sp.csc_matrix(np.triu(qps[0].H[b])), q=qps[0].r[b], A=sp.csc_matrix(qps[0].A[b]),
                    l=np.maximum(qps[0].l[b], -1e30), u=np.minimum(qps[0].h[b], 1e30), verbose=False,
                    eps_abs=eps or 1e-3, eps_rel=eps or 1e-3, polishing=False)
            solvers.append(s)

        def run():
            out = []
            for q in qps:
                x = np.empty_like(q.r)
                for b, s in enumerate(solvers):
                    s.update(q=q.r[b], l=np.maximum(q.l[b], -1e30), u=np.minimum(q.h[b], 1e30))
                    x[b] = s.solve().x
                out.append(x)
            return out
        return run
    meta = {"qps": n_qp, "rounds": len(qps), "active_fraction": active, "step": step}
    if osqp is None:
        meta["note"] = OSQP_MISSING
        return rows, meta
    record("OSQP default (set up once, updated)", osqp_solver(None))
    record("OSQP eps 1e-6 (set up once, updated)", osqp_solver(1e-6))
    return rows, meta


def sweep_speedup(n_r, repeats, workers=None):
    """Section 4: the same sweep (n_r values of R x hold/exchange on the paper's case) serial in this
    process and on a local Dask cluster (core.sweeps); rows with wall time, ms per run and the speed-up.
    The cluster's start-up and the workers' engine warm-up are timed apart; the sweep times are medians."""
    import os

    from core import sweeps
    spec = {"base": str(default_preset()),
            "vary": {"mpc.R": {"logspace": [1, 3, n_r]}, "coordination.scheme": ["hold", "exchange"]}}
    plan = sweeps.parse_spec(spec)
    n = len(plan.variants)
    sweeps.warm_up()                                     # this process's kernels, as each worker's
    load = [os.getloadavg()[0]]                          # other programs on the cores change the speed-up
    drop = ("run_wall_s", "wall_time_s", "worker")

    def rows_of(rows):
        return [{k: v for k, v in r.items() if k not in drop} for r in rows]

    def median_run(fn):        # (time, rows) of the median repeat, so that its rows explain its time
        runs = sorted((_median_time(fn, 1) for _ in range(repeats)), key=lambda tr: tr[0])
        return runs[len(runs) // 2]
    t_serial, serial = median_run(lambda: sweeps.run_plan(plan, workers=0))
    workers = workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    client, cluster = sweeps.connect(None, workers)
    try:
        client.wait_for_workers(workers)
        client.register_plugin(sweeps.EngineWarmup())
        startup = time.perf_counter() - t0
        t_cluster, par = median_run(lambda: sweeps.run_plan(plan, client=client))
    finally:
        client.close()
        cluster.close()
    same = rows_of(serial) == rows_of(par)
    load.append(os.getloadavg()[0])
    # speed-up = workers x busy / slower: how full the workers were kept (their runs' time over workers x
    # wall) and how much longer a run took on a worker than in the serial loop (shared cores, caches)
    run_s = sum(r["run_wall_s"] for r in serial), sum(r["run_wall_s"] for r in par)
    return [{"mode": "serial, this process", "workers": 1, "runs": n, "wall_s": t_serial,
             "per_run_ms": 1e3 * t_serial / n, "speedup": 1.0, "busy": run_s[0] / t_serial, "slower": 1.0,
             "startup_s": None, "rows_equal": True, "load_before": load[0], "load_after": load[1]},
            {"mode": "local Dask cluster", "workers": workers, "runs": n, "wall_s": t_cluster,
             "per_run_ms": 1e3 * t_cluster / n, "speedup": t_serial / t_cluster,
             "busy": run_s[1] / (workers * t_cluster), "slower": run_s[1] / run_s[0], "startup_s": startup,
             "rows_equal": same, "load_before": load[0], "load_after": load[1]}]


def _stepped(sc, steps):
    """Median step time (ms) over `steps` steps after an untimed first one, and the Simulation."""
    sim = core.Simulation(sc)
    sim.step()
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        if sim.step() is None:
            break
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times), sim


def avoidance(repeats, sizes):
    """Section 5: per-step cost of the safety filter, side by side with the same design without it."""
    rows = []
    base = core.load_preset(PRESETS / "paper-bodies.json")
    core.Simulation(base.with_preset_changes(duration=0.3)).run()       # compile the kernel outside the timings
    for label, sc in (("paper, no safety section", base.with_preset_changes(safety=None)),
                      ("paper-bodies, avoid off", base.with_preset_changes(safety={"avoid": False})),
                      ("paper-bodies, avoid on", base)):
        t, r = _median_time(lambda sc=sc: core.Simulation(sc).run(), repeats)
        sf = summarize(r)["safety"]
        rows.append({"case": label, "M": sc.M, "per_step_ms": 1e3 * t / r.steps, "run_s": t, "start_contacts": 0,
                     "contacts": sf["collisions"] + sf["obstacle_hits"], "min_gap_m": sf["min_pair_distance"],
                     "avoided_steps": int(r.avoided.any(axis=1).sum()), "max_slack_m": float(r.slack.max())})
    for M in sizes:
        path = PRESETS / f"swarm-tree-{M}.json"
        if not path.exists():
            continue
        plain = core.load_preset(path)
        steps = 20 if M < 1000 else 10
        for label, sc in ((f"tree-{M}, no safety section", plain),
                          (f"tree-{M}, radius 0.1, avoid off", plain.with_preset_changes(
                              safety={"radius": 0.1, "avoid": False})),
                          (f"tree-{M}, radius 0.1, avoid on", plain.with_preset_changes(
                              safety={"radius": 0.1, "avoid": True})),
                          (f"tree-{M}, radius 0.1, avoid on, each robot alone", plain.with_preset_changes(
                              safety={"radius": 0.1, "avoid": True, "solve": "each"}))):
            ms, sim = _stepped(sc, steps)
            r = sim.result()
            sf = summarize(r)["safety"]
            start = summarize(core.Simulation(sc).result())["safety"]
            rows.append({"case": label, "M": M, "per_step_ms": ms, "run_s": None,
                         "start_contacts": start["collisions"] + start["obstacle_hits"],
                         "contacts": sf["collisions"] + sf["obstacle_hits"], "min_gap_m": sf["min_pair_distance"],
                         "avoided_steps": int(r.avoided.any(axis=1).sum()), "max_slack_m": float(r.slack.max())})
    return _with_ratio(rows)


def _with_ratio(rows):
    """Each row's per-step time over its group's first row (the same design without a safety section)."""
    base = None
    for row in rows:
        if "no safety section" in row["case"]:
            base = row["per_step_ms"]
        row["ratio"] = row["per_step_ms"] / base if base else None
    return rows


AVOIDANCE_COLUMNS = [("case", "case"), ("M", "M"), ("per_step_ms", "per step [ms]"),
                     ("ratio", "vs no section"), ("start_contacts", "in contact at t=0"), ("contacts", "contacts"),
                     ("min_gap_m", "closest centres [m]"), ("avoided_steps", "steps filtered"),
                     ("max_slack_m", "max slack [m]")]


def avoidance_main(a) -> int:
    """`formation-designer bench --avoidance`: section 5 alone (the safety filter's cost, side by side)."""
    rows = avoidance(a.repeats or (2 if a.quick else 5), (100,) if a.quick else (100, 1000))
    print(table(rows, AVOIDANCE_COLUMNS, "5. Avoiding contacts (core.safety): the same design with and without, "
                f"per step (1-min load average {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores)"), flush=True)
    return 0


def _fmt(v, nd=3):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}g}"
    if isinstance(v, list):
        return "/".join(f"{x:.1f}" for x in v)
    return str(v)


def table(rows, cols, title):
    """Plain-text table of rows (dicts); cols are (key, heading) pairs."""
    head = [c[1] for c in cols]
    body = [[_fmt(r[c[0]]) for c in cols] for r in rows]
    w = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    lines = [title, "  ".join(h.ljust(w[i]) for i, h in enumerate(head)), "  ".join("-" * x for x in w)]
    lines += ["  ".join(b[i].ljust(w[i]) for i in range(len(w))) for b in body]
    return "\n".join(lines)


SESSIONS = whole_list("session counts", 1, 200)
PROCESSES = whole_list("process counts", 1, 64)


SECONDS = number("a number of seconds", 0.0, 1e5)


# (key, measure, column heading); the issue's target, where it sets one, is app.classroom.TARGETS[key]
CLASSROOM_COLUMNS = (
    ("click_status_p50_s", "click -> status p50 [s]", "click p50"),
    ("click_status_p95_s", "click -> status p95 [s]", "click p95"),
    ("edit_title_p50_s", "edit -> title p50 [s]", "title p50"),
    ("edit_title_p95_s", "edit -> title p95 [s]", "title p95"),
    ("edit_prediction_p50_s", "edit -> new prediction p50 [s]", "pred. p50"),
    ("edit_prediction_p95_s", "edit -> new prediction p95 [s]", "pred. p95"),
    ("drag_prediction_p95_s", "drag end -> new prediction p95 [s]", "drag pred. p95"),
    ("kB_s_per_client", "received per client [kB/s]", "kB/s"),
    ("messages_s_per_client", "messages per client [1/s]", "msg/s"),
    ("server_cores", "server CPU [cores]", "cores"),
    ("cores_per_session", "server CPU per session [cores]", "cores/session"),
    ("run_speed_min", "slowest run [x real time]", "slowest run"),
    ("run_speed_p50", "median run [x real time]", "median run"),
)


def _target(key: str) -> str | None:
    from app.classroom import TARGETS
    t = TARGETS.get(key)
    return None if t is None else (f">= {t:g}" if key == "run_speed_min" else f"<= {t:g}")


def _met(key: str, v: float | None) -> str:
    from app.classroom import TARGETS
    t = TARGETS.get(key)
    if t is None or v is None:
        return "-"
    return "yes" if (v >= t if key == "run_speed_min" else v <= t) else "NO"


def classroom_tables(rows: list[dict[str, Any]]) -> str:
    """The classroom figures: one row per measure (one classroom) or one row per size (several), with
    the issue's targets beside them."""
    r0 = rows[0]
    ks = sorted({r["processes"] for r in rows})
    title = (f"Classroom: paper preset ({r0['duration']:g} s runs) at 1x, histories filled to t = {r0['warm_t']:g} s, "
             f"{'/'.join(map(str, ks))} server process(es), about {r0['seconds']:g} s measured; "
             f"{os.cpu_count()} cores")
    if len(rows) == 1:
        body = [{"measure": m, "value": r0[k], "target": _target(k), "met": _met(k, r0[k])}
                for k, m, _ in CLASSROOM_COLUMNS]
        out = table(body, [("measure", "measure"), ("value", "measured"), ("target", "target"), ("met", "met")],
                    title + f", {r0['sessions']} sessions")
    else:
        cols = [("processes", "processes"), ("sessions", "sessions"), *((k, h) for k, _, h in CLASSROOM_COLUMNS)]
        trow = {"processes": "target", "sessions": "", **{k: _target(k) for k, _, _ in CLASSROOM_COLUMNS}}
        out = table([*rows, trow], cols, title)
    extra = [f"  {r['processes']} process(es), {r['sessions']} sessions: samples {r['samples']}, {r['drags']} drags, "
             f"1-min load average {r['load_1min'][0]:.1f} before, {r['load_1min'][1]:.1f} after"
             + (f", waits that ran out: {r['timeouts']}" if r["timeouts"] else "") for r in rows]
    return out + "\n" + "\n".join(extra)


LECTURE_CORES = 0.5        # issue 11: a lecture watched by 50 uses less than half a core


def lecture_table(rows: list[dict[str, Any]]) -> str:
    """The lecture figures, one row per number of viewers."""
    cols = [("viewers", "viewers"), ("server_cores", "server CPU [cores]"), ("kB_s_per_viewer", "kB/s per viewer"),
            ("messages_s_per_viewer", "msg/s per viewer"), ("viewer_lag_p95_s", "viewer behind p95 [s]"),
            ("run_speed", "run [x real time]"), ("met", f"< {LECTURE_CORES:g} core")]
    body = [{**r, "met": "-" if r["server_cores"] is None else ("yes" if r["server_cores"] < LECTURE_CORES
                                                                  else "NO")} for r in rows]
    r0 = rows[0]
    return table(body, cols, f"Lecture (serve --lecture): the lecturer plays the paper preset ({r0['duration']:g} s "
                             f"run) at 1x, histories filled to t = {r0['warm_t']:g} s, viewers watch; about "
                             f"{r0['seconds']:g} s measured; {os.cpu_count()} cores")


def classroom_main(a) -> int:
    """`bench --classroom N[,N...] [--lecture]`: the classroom (app.classroom.bench) or lecture table; returns 0."""
    from app import classroom
    def log(msg: str) -> None:
        print(f"[classroom] {msg}", file=sys.stderr, flush=True)
    if a.lecture:
        lrows = classroom.lecture_bench(a.classroom, seconds=a.seconds, warm_t=a.warm_up, log=log)
        print(lecture_table(lrows), flush=True)
        if a.json:
            from core.preset_io import atomic_write
            atomic_write(a.json, json.dumps({"lecture": lrows}, indent=2, default=float))
            print(f"\nwrote {a.json}")
        return 0
    rows = classroom.bench(a.classroom, processes=a.processes, seconds=a.seconds, warm_t=a.warm_up,
                           drag_every=a.drag_every, log=log)
    print(classroom_tables(rows), flush=True)
    if a.json:
        from core.preset_io import atomic_write
        atomic_write(a.json, json.dumps({"classroom": rows}, indent=2, default=float))
        print(f"\nwrote {a.json}")
    return 0


def main(argv=None) -> int:
    """`formation-designer bench [--json FILE] [--quick] [--repeats N]`: print the sections; returns 0.
    With --classroom: the classroom measures instead."""
    ap = argparse.ArgumentParser(prog="formation-designer bench", description=__doc__.split("\n")[0])
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no 1000-follower cases")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--avoidance", action="store_true", help="section 5 alone: what avoiding contacts costs")
    ap.add_argument("--classroom", type=SESSIONS, metavar="N[,N...]",
                    help="measure a classroom of N browserless sessions instead (a list: one server and row per N)")
    ap.add_argument("--processes", type=PROCESSES, default=[1], metavar="K[,K...]",
                    help="--classroom: server processes on the one port (default 1; a list: each, side by side)")
    ap.add_argument("--seconds", type=SECONDS, default=60.0, metavar="S",
                    help="--classroom: measured wall seconds per classroom (default 60)")
    ap.add_argument("--warm-up", type=float, default=150.0, metavar="T",
                    help="--classroom: play each run at the fastest speed to T simulated s first, so that trails "
                         "and plots are full (default 150 s: full trails)")
    ap.add_argument("--lecture", action="store_true",
                    help="--classroom N: a lecture (serve --lecture) watched by N viewers instead of N sessions")
    ap.add_argument("--drag-every", type=int, default=4, metavar="J",
                    help="--classroom: every J-th student also drags a slot (default 4; 0: nobody drags)")
    a = ap.parse_args(argv)
    if a.classroom:
        if not all(1 <= k <= 64 for k in a.processes) or a.warm_up < 0 or a.drag_every < 0:
            ap.error("--processes must be 1 to 64, --warm-up and --drag-every >= 0")
        return classroom_main(a)
    if a.avoidance:
        return avoidance_main(a)
    repeats = a.repeats or (2 if a.quick else 5)
    sizes = (5, 20, 100) if a.quick else (5, 20, 100, 1000)
    out: dict[str, Any] = {"machine": {"python": sys.version.split()[0], "numpy": np.__version__}}
    out["paper"] = paper_runs(repeats)
    print(table(out["paper"], [("case", "case"), ("solver", "solver"), ("wall_s", "30 s run [s]"),
                               ("per_step_ms", "per step [ms]"), ("gpnn_iterations_per_step", "GPNN it/step"),
                               ("rounds_per_step", "rounds/step (hdg/lat)"), ("shape_error_m", "shape err [m]")],
                "1. Paper preset, whole 30 s run (median of repeats)"), flush=True)
    out["scaling"] = scaling(10 if a.quick else 20, sizes)
    print("\n" + table(out["scaling"], [("graph", "graph"), ("M", "M"), ("step_ms", "step [ms]"),
                                        ("real_time_factor", "x real time"), ("rounds_per_step", "rounds/step"),
                                        ("consistent", "plans consistent"),
                                        ("steps_timed", "steps timed")],
                       "2. Scaling, exchange scheme, time per closed-loop step (T = 0.1 s)"), flush=True)
    out["qp_batch"] = []
    for step in (1, 50):    # step 1: start-up, increment limits active; step 50: typical, none active
        rows, meta = qp_batch(repeats, step)
        out["qp_batch"].append({"rows": rows, **meta})
        print("\n" + table(rows, [("solver", "solver"), ("us_per_qp", "us per QP"),
                                  ("max_error", "max error vs exact")],
                           f"3. One step's lateral QP batch (paper run, step {meta['step']}: {meta['qps']} QPs in "
                           f"{meta['rounds']} exchange rounds, {meta['active_fraction']:.0%} with an active "
                           "constraint), median of repeats"), flush=True)
        if meta.get("note"):
            print(meta["note"], flush=True)
    out["sweep"] = sweep_speedup(4 if a.quick else 16, max(1, min(repeats, 3)))
    print("\n" + table(out["sweep"], [("mode", "mode"), ("workers", "workers"), ("runs", "runs"),
                                      ("wall_s", "sweep [s]"), ("per_run_ms", "per run [ms]"),
                                      ("speedup", "speed-up"), ("busy", "workers busy"),
                                      ("slower", "run time vs serial"), ("startup_s", "start-up + warm-up [s]"),
                                      ("rows_equal", "rows equal serial")],
                       "4. Sweep of paper-case runs (R x hold/exchange, 30 s each), serial vs local Dask cluster "
                       "(median of repeats; start-up not in the sweep time; 1-min load average "
                       f"{out['sweep'][0]['load_before']:.2f} before, {out['sweep'][0]['load_after']:.2f} after, "
                       f"{os.cpu_count()} cores)"), flush=True)
    out["avoidance"] = avoidance(repeats, (100,) if a.quick else (100, 1000))
    print("\n" + table(out["avoidance"], AVOIDANCE_COLUMNS,
                        "5. Avoiding contacts (core.safety): the same design with and without, per step"),
          flush=True)
    if a.json:
        from core.preset_io import atomic_write
        atomic_write(a.json, json.dumps(out, indent=2, default=float))
        print(f"\nwrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
