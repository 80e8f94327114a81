"""formation-designer bench: everything measured in one run, so that ratios hold on a shared machine.
main prints the sections; engine, qp, sweep, avoidance and classroom measure them; tables formats them.

Each figure is the median of several repeats. Sections:
 1. the paper's preset, whole 30 s run: schemes x solvers (and the numpy reference of the kernel);
    1b. the network off and on side by side, against the 2x target (network);
 2. scaling: M = 5, 20, 100, 1000 on a binary tree and a directed chain, time per closed-loop step, with
    the Jacobi rounds and the topological pass (coordination.order, core.topo) side by side;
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
import sys
from typing import Any

import numpy as np

from app.logs import add_arguments as add_log_arguments
from app.logs import setup as setup_logging

from .avoidance import AVOIDANCE_COLUMNS, avoidance, avoidance_main
from .classroom import PROCESSES, SECONDS, SESSIONS, classroom_main
from .engine import paper_runs, scaling
from .measure import _run
from .network import COLUMNS as NETWORK_COLUMNS
from .network import network_pairs
from .qp import OSQP_MISSING, qp_batch
from .sweep import sweep_speedup
from .tables import table

__all__ = ["main", "paper_runs", "scaling", "qp_batch", "OSQP_MISSING", "sweep_speedup", "avoidance", "table"]


def main(argv=None) -> int:
    """`formation-designer bench [--json FILE] [--quick] [--repeats N]`: print the sections; returns 0.
    With --classroom: the classroom measures instead."""
    ap = _parser()
    a = ap.parse_args(argv)
    setup_logging(verbose=a.verbose, quiet=a.quiet)
    if a.redraw:
        from .redraw import redraw_main
        return redraw_main(a.redraw, a.seconds, a.warm_up, max(1, a.drag_every))
    if a.classroom:
        if not all(1 <= k <= 64 for k in a.processes) or a.warm_up < 0 or a.drag_every < 0:
            ap.error("--processes must be 1 to 64, --warm-up and --drag-every >= 0")
        if a.preset is not None:
            from core import PresetError, read_preset
            try:
                read_preset(a.preset)
            except PresetError as e:
                ap.error(f"--preset: {e}")
        return classroom_main(a)
    if a.avoidance:
        return avoidance_main(a)
    repeats = a.repeats or (2 if a.quick else 5)
    sizes = (5, 20, 100) if a.quick else (5, 20, 100, 1000)
    if a.network:
        print(_network_table(network_pairs(repeats, _run)), flush=True)
        return 0
    if a.scaling:
        print(_scaling_table(scaling(10 if a.quick else 20, sizes)), flush=True)
        return 0
    if a.sweep:
        print(_sweep_table(sweep_speedup(4 if a.quick else 16, max(1, min(repeats, 3)))), flush=True)
        return 0
    out: dict[str, Any] = {"machine": {"python": sys.version.split()[0], "numpy": np.__version__}}
    out["paper"] = paper_runs(repeats)
    print(table(out["paper"], [("case", "case"), ("solver", "solver"), ("wall_s", "30 s run [s]"),
                               ("per_step_ms", "per step [ms]"), ("gpnn_iterations_per_step", "GPNN it/step"),
                               ("rounds_per_step", "rounds/step (hdg/lat)"), ("shape_error_m", "shape err [m]")],
                "1. Paper preset, whole 30 s run (median of repeats)"), flush=True)
    out["network"] = network_pairs(repeats, _run)
    print("\n" + _network_table(out["network"]), flush=True)
    out["scaling"] = scaling(10 if a.quick else 20, sizes)
    print("\n" + _scaling_table(out["scaling"]), flush=True)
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
    print("\n" + _sweep_table(out["sweep"]), flush=True)
    out["avoidance"] = avoidance(repeats, (100,) if a.quick else (100, 1000))
    print("\n" + table(out["avoidance"], AVOIDANCE_COLUMNS,
                        "5. Avoiding contacts (core.safety): the same design with and without, per step"),
          flush=True)
    if a.json:
        from core.preset_io import atomic_write
        atomic_write(a.json, json.dumps(out, indent=2, default=float))
        print(f"\nwrote {a.json}")
    return 0


def _scaling_table(rows) -> str:
    """Section 2's table, the chain-1000 target and the machine's load in the title."""
    return table(rows, [("graph", "graph"), ("M", "M"), ("order", "order"), ("step_ms", "step [ms]"),
                        ("real_time_factor", "x real time"), ("rounds_per_step", "rounds/step"),
                        ("consistent", "plans consistent"), ("steps_timed", "steps timed")],
                 "2. Scaling, exchange scheme, time per closed-loop step (T = 0.1 s; target chain 1000 <= 100 "
                 f"ms, plans consistent; 1-min load average {os.getloadavg()[0]:.2f})")


def _sweep_table(rows) -> str:
    """Section 4's table, its target and the machine's load in the title."""
    return table(rows, [("mode", "mode"), ("workers", "workers"), ("runs", "runs"), ("wall_s", "sweep [s]"),
                        ("per_run_ms", "per run [ms]"), ("speedup", "speed-up"), ("busy", "workers busy"),
                        ("slower", "run time vs serial"), ("startup_s", "start-up + warm-up [s]"),
                        ("rows_equal", "rows equal serial"), ("cpu_per_run_ms", "CPU per run [ms]"),
                        ("load_1min", "load (1 min)")],
                 "4. Sweep of paper-case runs (R x hold/exchange, 30 s each), serial vs local Dask cluster "
                 "(target: speed-up >= 1.7 with 2 workers on an idle machine; median of repeats; start-up not in "
                 f"the sweep time; 1-min load average {rows[0]['load_before']:.2f} before, "
                 f"{rows[0]['load_after']:.2f} after, {os.cpu_count()} cores)")


def _network_table(rows) -> str:
    return table(rows, NETWORK_COLUMNS, "1b. Paper preset, network off and on, whole 30 s run, in turns (median "
                 f"of repeats; 1-min load average {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores)")


def _parser() -> argparse.ArgumentParser:
    """bench's own parser (the arguments after `formation-designer bench`)."""
    ap = argparse.ArgumentParser(prog="formation-designer bench", description=__doc__.split("\n")[0])
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no 1000-follower cases")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--avoidance", action="store_true", help="section 5 alone: what avoiding contacts costs")
    ap.add_argument("--network", action="store_true", help="section 1b alone: the network off and on (2x target)")
    ap.add_argument("--scaling", action="store_true", help="section 2 alone: time per step, Jacobi vs topological")
    ap.add_argument("--sweep", action="store_true", help="section 4 alone: the sweep, serial vs the local cluster")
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
    ap.add_argument("--preset", metavar="FILE", default=None,
                    help="--classroom: the design every student plays (default: the paper's)")
    ap.add_argument("--drag-every", type=int, default=4, metavar="J",
                    help="--classroom: every J-th student also drags a slot (default 4; 0: nobody drags)")
    ap.add_argument("--redraw", type=SESSIONS, metavar="N[,N...]",
                    help="measure drag -> redraw server-side on N sessions instead (with --seconds, --warm-up, "
                         "--drag-every)")
    add_log_arguments(ap)
    return ap

