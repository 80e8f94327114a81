"""Section 4: a sweep of paper-case runs one after another in this process against a local Dask cluster."""
from __future__ import annotations

import os
import time

from app.paths import default_preset

from .measure import _median_time


def sweep_speedup(n_r, repeats, workers=None):
    """Section 4: the same sweep (n_r values of R x hold/exchange on the paper's case) serial in this
    process and on a local Dask cluster (app.sweeps); rows with wall time, ms per run and the speed-up.
    The cluster's start-up and the workers' engine warm-up are timed apart; the sweep times are medians."""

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
