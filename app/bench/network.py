"""`formation-designer bench`, section 1b: the network on and off side by side (issue 22's target: an active
network section costs at most 2x the perfect run, docs/NETWORK.md "Compiled lossy path").

Off and on are timed in turns (off, on 1, on 2, ..., repeated), so that a shared machine's load falls on
both alike; each figure is the median of the repeats, each ratio the on run's median over the off run's. The
ratio is given on wall time and on the process's CPU time: CPU time leaves out the time spent waiting for a
core, so on a loaded machine it is the steadier of the two (the target is met when both are within it)."""
from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import core
from app.paths import default_preset
from core.metrics import summarize

TARGET = 2.0      # network on / off, per run
CASES: list[tuple[str, dict[str, Any]]] = [
    ("network off (perfect)", {}),
    ("on: all delivered", {"network": {"range": 1e5}}),
    ("on: loss 0.3", {"network": {"loss": 0.3, "seed": 7}}),
    ("on: loss 0.3, bursts of 4", {"network": {"loss": 0.3, "burst": 4.0, "seed": 7}}),
]
COLUMNS = [("case", "case"), ("backend", "backend"), ("wall_s", "30 s run [s]"), ("ratio", "on / off"),
           ("cpu_s", "CPU [s]"), ("cpu_ratio", "CPU on / off"), ("target", "target"), ("met", "met"),
           ("shape_error_m", "shape err [m]")]


def network_pairs(repeats: int, run: Callable[[Any, str], Any]) -> list[dict[str, Any]]:
    """Rows (case, backend, wall_s, ratio to the off run, cpu_s, cpu_ratio, target, met, shape_error_m) of the
    paper's 30 s run with the network off and on, compiled, plus the numpy reference of the lossy case; run(sc, backend)
    -> a Result (app.bench._run)."""
    base = core.load_preset(default_preset())
    runs = [(label, "auto", base.with_preset_changes(**ch)) for label, ch in CASES]
    runs.append(("on: loss 0.3", "numpy", base.with_preset_changes(**CASES[2][1])))
    for _, backend, sc in runs:          # compile (and load the caches) outside the timings
        run(sc.with_preset_changes(duration=0.3), backend)
    times: list[list[float]] = [[] for _ in runs]
    cpus: list[list[float]] = [[] for _ in runs]
    results: list[Any] = [None] * len(runs)
    for rep in range(repeats):
        for n, (_, backend, sc) in enumerate(runs):
            if backend == "numpy" and rep >= min(repeats, 2):
                continue                 # the slow reference: two repeats are enough
            t0, c0 = time.perf_counter(), time.process_time()
            results[n] = run(sc, backend)
            times[n].append(time.perf_counter() - t0)
            cpus[n].append(time.process_time() - c0)
    off, cpu_off = statistics.median(times[0]), statistics.median(cpus[0])
    rows = []
    for n, (label, backend, _) in enumerate(runs):
        t, c = statistics.median(times[n]), statistics.median(cpus[n])
        on, judged = n > 0, n > 0 and backend == "auto"
        rows.append({"case": label, "backend": "compiled" if backend == "auto" else "numpy", "wall_s": t,
                     "ratio": t / off if on else None, "cpu_s": c, "cpu_ratio": c / cpu_off if on else None,
                     "target": f"<= {TARGET:g}" if judged else "-",
                     "met": ("yes" if max(t / off, c / cpu_off) <= TARGET else "NO") if judged else "-",
                     "shape_error_m": summarize(results[n])["final"]["shape_error"]})
    return rows

