"""What the sections share: the bundled presets, the median of repeats, one run with a chosen backend and a
run of its first steps."""
from __future__ import annotations

import statistics
import time

import core
from app.paths import presets_dir
from core.controller import Controller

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


def _stepped(sc, steps):
    """Median step time (ms) over `steps` steps after an untimed first one, the Simulation, and the median
    CPU time of this process per step (ms): on a loaded machine a longer step is preempted more often, so
    wall-clock ratios overstate it; CPU time does not."""
    sim = core.Simulation(sc)
    sim.step()
    times, cpu = [], []
    for _ in range(steps):
        t0, c0 = time.perf_counter(), time.process_time()
        if sim.step() is None:
            break
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return 1e3 * statistics.median(times), sim, 1e3 * statistics.median(cpu)
