"""Sweeps and Monte Carlo: many runs of variants of one preset, here or on a Dask cluster (the pandas API).
spec: reading a spec; plan: its variants; runs: one run -> one row; execution: Dask; table, figure: the results.

A sweep spec (a dict, or the JSON of ``formation-designer sweep SPEC.json``)::

    {"base": "presets/paper-section-vi.json",        # a preset file (or a preset dict)
     "vary": {"mpc.R": [10, 100, 1000],               # dotted paths into the preset: lists of values,
              "coordination.scheme": ["hold", "exchange"],
              "mpc.Q": {"linspace": [1e3, 1e4, 4]}},  # {"linspace": [a, b, n]}, {"logspace": [a, b, n]}
     "samples": 1, "perturb": {"start_xy": 0.0, "start_theta": 0.0}, "seed": 0,
     "plot": {"x": "mpc.R", "y": "settling_time", "color": "coordination.scheme", "logx": true}}

The runs are the full grid of ``vary`` (in the spec's order, the last path varying fastest) times
``samples``. Paths are those of the preset schema, list entries by their 0-based index as in the
preset's error messages (``followers.2.offset``, ``graph.A.0.2``). ``logspace`` is numpy's: 10**a to
10**b. With perturbation, sample s of every grid point starts from the same random draw (common random
numbers, so grid points are compared on equal starts): its seed is ``sample_seed(seed, s)`` and each
follower's start x, y move by uniform(-start_xy, start_xy) m and theta by uniform(-start_theta,
start_theta) rad, drawn as ``perturb_poses`` says. Every variant is a complete preset, validated before
anything runs, and identified by ``run_id``, a hash of its canonical JSON: a direct ``run`` of that
preset gives the same summary (``run_variant`` is the command line's path: analyze, simulate,
summarize).

One run gives one flat row (``flatten``): the varied values (columns named by their paths), ``sample``
and ``sample_seed``, ``run_id``, ``error`` (None, or why the run failed: a failing run is a row, never
the end of the sweep), every scalar of summary.json under its dotted path (lists by index:
``solver.rounds_per_step.0`` is the heading subsystem's), ``run_wall_s`` (the whole run on its worker, s)
and ``worker`` (the Dask worker's address, or ``local`` for a run in this process).

``sweep(spec)`` runs them on a Dask cluster (``distributed``): a local one of ``workers`` processes
(default: one per core) started and stopped here, or an existing one at ``scheduler``; ``workers=0``
runs them one after the other in this process. Each worker imports the engine and loads the compiled
kernels once, when it starts (``EngineWarmup``), not once per run. With a ``journal`` file, finished
rows are appended as they arrive and a sweep started again with the same journal only runs what is
missing.
"""
from __future__ import annotations

from .execution import RETRIES, EngineWarmup, chunk_size, connect, run_chunk, run_plan, sweep, warm_up
from .journal import read_journal
from .plan import Plan, SweepError, Variant, perturb_poses, run_id, sample_seed
from .runs import LOCAL, flatten, full_row, run_variant, simulate_preset
from .spec import MAX_RUNS, load_base, parse_spec, resolve_column
from .table import plot_table, to_frame

__all__ = ["RETRIES", "EngineWarmup", "chunk_size", "run_chunk", "connect", "run_plan", "sweep", "warm_up",
           "read_journal", "Plan",
           "SweepError", "Variant", "perturb_poses", "run_id", "sample_seed", "LOCAL", "flatten", "full_row",
           "run_variant", "simulate_preset", "MAX_RUNS", "load_base", "parse_spec", "resolve_column",
           "plot_table", "to_frame"]
