"""Section 4: a sweep of paper-case runs one after another in this process against a local Dask cluster."""
from __future__ import annotations

import os
import time

from app.paths import default_preset

from .measure import _median_time


def sweep_speedup(n_r, repeats, workers=None):
    """Section 4: the same sweep (n_r values of R x hold/exchange on the paper's case) serial in this
    process and on a local Dask cluster (app.sweeps), one run per task (as before issue 25) and chunked
    (several runs per task, the default); rows with wall time, ms per run, the speed-up and the 1-min load
    average after each. The cluster's start-up and the workers' engine warm-up are timed apart; the sweep
    times are medians."""

    from app import sweeps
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
    c0 = time.process_time()
    t_serial, serial = median_run(lambda: sweeps.run_plan(plan, workers=0))
    cpu = [(time.process_time() - c0) / (repeats * n)]   # CPU s per run: a run's cost, waits for a core left out
    load.append(os.getloadavg()[0])
    workers = workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    client, cluster = sweeps.connect(None, workers)
    modes = []
    try:
        client.wait_for_workers(workers)
        client.register_plugin(sweeps.EngineWarmup())
        startup = time.perf_counter() - t0
        for label, chunk in (("local Dask cluster, 1 run per task", 1),
                             (f"local Dask cluster, {sweeps.chunk_size(n, workers)} runs per task", None)):
            c0 = _worker_cpu(client)
            t, rows = median_run(lambda chunk=chunk: sweeps.run_plan(plan, client=client, chunk=chunk))
            cpu.append((_worker_cpu(client) - c0) / (repeats * n))
            load.append(os.getloadavg()[0])
            modes.append((label, t, rows, load[-1]))
    finally:
        client.close()
        cluster.close()
    # speed-up = workers x busy / slower: how full the workers were kept (their runs' time over workers x
    # wall) and how much longer a run took on a worker than in the serial loop (shared cores, caches)
    run_s = sum(r["run_wall_s"] for r in serial)
    out = [{"mode": "serial, this process", "workers": 1, "runs": n, "wall_s": t_serial,
            "per_run_ms": 1e3 * t_serial / n, "speedup": 1.0, "busy": run_s / t_serial, "slower": 1.0,
            "startup_s": None, "rows_equal": True, "load_1min": load[1], "cpu_per_run_ms": 1e3 * cpu[0]}]
    for (label, t, rows, ld), c in zip(modes, cpu[1:], strict=True):
        par_s = sum(r["run_wall_s"] for r in rows)
        out.append({"mode": label, "workers": workers, "runs": n, "wall_s": t, "per_run_ms": 1e3 * t / n,
                    "speedup": t_serial / t, "busy": par_s / (workers * t), "slower": par_s / run_s,
                    "startup_s": startup, "rows_equal": rows_of(rows) == rows_of(serial), "load_1min": ld,
                    "cpu_per_run_ms": 1e3 * c})
    for r in out:
        r["load_before"], r["load_after"] = load[0], load[-1]
    return out


def _worker_cpu(client) -> float:
    """The CPU seconds the cluster's worker processes have used so far, summed (all their threads: the runs
    and Dask's own work)."""
    return float(sum(client.run(time.process_time).values()))
