"""Running a plan: in this process or on a Dask cluster (local or remote), each worker warmed up once,
runs lost by the cluster submitted again, finished rows journaled as they arrive."""
from __future__ import annotations

import json
import os
import uuid
from collections.abc import Callable

from distributed.diagnostics.plugin import WorkerPlugin

from .journal import _append, read_journal
from .plan import Plan, Variant
from .runs import full_row, run_variant, simulate_preset
from .spec import parse_spec
from .table import to_frame


class EngineWarmup(WorkerPlugin):
    """A Dask worker plugin: import the engine and load (or compile) its numba kernels once per worker,
    when the worker starts, by a 1-step run of the paper-sized case, so no run pays for it."""
    name = "formation-designer-engine"
    idempotent = True

    def setup(self, worker=None) -> None:
        """Called by each worker once (also by workers that join later)."""
        warm_up()

    def teardown(self, worker=None) -> None:
        """Nothing to release."""


_WARM = {"count": 0}


def warm_up() -> int:
    """Import the engine and run one step of a small case with the compiled backend; returns how many
    times this process has done so (1 after the first call: it is done once)."""
    if _WARM["count"] == 0:
        from core.simulate import Simulation  # noqa: F401 - the import is the point
        data = {"schema_version": 1, "name": "warm-up", "duration": 0.1,
                "leader": {"pose": [0, 0, 0], "v": 0.4, "omega": 0.2},
                "followers": [{"pose": [0.3, 0, 0], "offset": [0.25, 0]}, {"pose": [0, 0.3, 0], "offset": [0, 0.25]}],
                "graph": {"A": [[0, 1], [0, 0]], "B": [0, 1]}}
        for scheme in ("exchange", "hold"):
            data["coordination"] = {"scheme": scheme}
            simulate_preset(json.dumps(data))
        _WARM["count"] += 1
    return _WARM["count"]


# A local sweep cluster's workers without the dashboard's statistical profiler (it samples the running
# run's stack every 10 ms) and with their health checks at 1-2 s instead of 20-500 ms: measured on idle
# workers, 31 ms of CPU per second for two of them with the profiler off alone, 5.8 ms with all four (57 ms
# with none); a sweep wants the cores for its runs (issue 25). A cluster of your own keeps its settings.
QUIET_WORKERS = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                 "distributed.worker.memory.monitor-interval": "1s",
                 "distributed.admin.system-monitor.interval": "2s"}


def connect(scheduler: str | None, workers: int | None):
    """(client, cluster or None): connected to scheduler, or a new local cluster of processes."""
    import dask
    from distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler, timeout="10s"), None
    n = workers or os.cpu_count() or 1
    # its HTTP server (health, and the dashboard if bokeh is installed) on a free port of 127.0.0.1: the
    # default :8787 of all interfaces may be taken, and nothing here should listen beyond this machine
    with dask.config.set(QUIET_WORKERS):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                               host="127.0.0.1", silence_logs=40)
    return Client(cluster), cluster


def run_plan(plan: Plan, *, scheduler: str | None = None, workers: int | None = None, client=None,
             journal=None, keep: bool = False, progress: Callable[[int, int], None] | None = None,
             on_result: Callable[[Variant, dict], None] | None = None, chunk: int | None = None) -> list[dict]:
    """Run a plan's variants; their full rows, in the plan's order.

    Where: ``client`` (a distributed.Client), else the cluster at ``scheduler``, else ``workers`` = 0:
    this process, one run after another, else a local cluster of ``workers`` processes (None: one per
    core), stopped at the end. ``journal``: a file of finished rows, read first (those runs are not run
    again) and appended to as runs finish. ``progress(done, total)`` after each run; ``on_result(variant,
    run_variant's dict)`` for each run done now (e.g. to keep its files). Identical variants run once.
    ``chunk``: runs per cluster task (None: chunk_size, several when there are many runs per worker thread).
    """
    done: dict[str, dict] = read_journal(journal) if journal is not None else {}
    todo: dict[str, Variant] = {}
    for v in plan.variants:
        if v.run_id not in done and v.run_id not in todo:
            todo[v.run_id] = v
    total = len({v.run_id for v in plan.variants})
    n_done = total - len(todo)
    if progress:
        progress(n_done, total)
    f = open(journal, "a", encoding="utf-8") if journal is not None else None   # noqa: SIM115 - closed below

    def finish(v: Variant, out: dict) -> None:
        nonlocal n_done
        done[v.run_id] = out["row"]
        if f is not None and not _transient(out["row"]):
            _append(f, v.run_id, out["row"])
        if on_result:
            on_result(v, out)
        n_done += 1
        if progress:
            progress(n_done, total)

    try:
        if todo and client is None and workers == 0 and not scheduler:
            for v in todo.values():
                finish(v, run_variant(v.preset_json, keep))
        elif todo:
            own = None
            if client is None:
                client, own = connect(scheduler, workers)
            try:
                _run_dask(client, todo, keep, finish, chunk)
            finally:
                if own is not None:
                    client.close()
                    own.close()
    finally:
        if f is not None:
            f.close()
    return [full_row(v, done[v.run_id]) for v in plan.variants]


def _transient(row: dict) -> bool:
    """A row whose error came from the cluster (a lost worker), not from the run: not journaled, so retried."""
    return bool(row.get("error")) and str(row["error"]).startswith("cluster: ")


RETRIES = 2     # times a run whose task failed on the cluster (a worker lost) is submitted again


CHUNKS_PER_THREAD = 4   # tasks per worker thread at least, so a slow chunk does not leave the others idle
CHUNK_MAX = 8           # runs per task at most


def chunk_size(runs: int, threads: int) -> int:
    """Runs per task for `runs` runs on `threads` worker threads (0: none known yet): one task's cost (its
    messages, the scheduler's bookkeeping) is shared by several runs, while every thread still gets about
    CHUNKS_PER_THREAD tasks to balance the load with."""
    if threads < 1:
        return 1
    return max(1, min(CHUNK_MAX, runs // (CHUNKS_PER_THREAD * threads)))


def run_chunk(preset_jsons: list[str], keep: bool = False) -> list[dict]:
    """Several runs in one task (run_variant each, in order), on a worker whose engine is already warm."""
    return [run_variant(p, keep) for p in preset_jsons]


def _run_dask(client, todo: dict[str, Variant], keep: bool, finish, chunk: int | None = None) -> None:
    """Run todo's variants on the cluster, finish(variant, run_variant's dict) each as it ends, `chunk` runs per
    task (None: chunk_size for the cluster's threads). run_variant never raises, so a task that fails was lost
    by the cluster (a worker died, the task was killed): its runs are submitted again one per task, each up to
    RETRIES times, then its row says why (and, not journaled, a resume retries it)."""
    from distributed import as_completed
    client.register_plugin(EngineWarmup())
    token = uuid.uuid4().hex[:8]    # keys unique to this call: a key the scheduler still holds is not re-run
    tries = dict.fromkeys(todo, 0)
    items = list(todo.items())
    size = chunk or chunk_size(len(items), sum(client.nthreads().values()))

    def submit(group: list[tuple[str, Variant]]):
        rid = group[0][0]
        if len(group) > 1:
            return client.submit(run_chunk, [v.preset_json for _, v in group], keep,
                                 key=f"formation-runs-{rid}-{len(group)}-{token}", pure=False)
        key = f"formation-run-{rid}-{token}" + (f"-retry{tries[rid]}" if tries[rid] else "")
        return client.submit(run_variant, group[0][1].preset_json, keep, key=key, pure=False)
    futures = {submit(items[a:a + size]): items[a:a + size] for a in range(0, len(items), size)}
    try:
        pending = as_completed(list(futures))
        for fut in pending:
            group = futures.pop(fut)
            try:
                outs = fut.result()
                outs = [outs] if len(group) == 1 else outs
            except Exception as e:  # noqa: BLE001 - a worker lost, the task killed: again, then the row says so
                for rid, v in group:
                    if tries[rid] < RETRIES or len(group) > 1:
                        tries[rid] += len(group) == 1       # a lost chunk: its runs again, one per task
                        again = submit([(rid, v)])
                        futures[again] = [(rid, v)]
                        pending.add(again)
                        continue
                    finish(v, {"row": {"error": f"cluster: {type(e).__name__}: {e}", "run_wall_s": None,
                                       "worker": None}, "summary": None, "result": None})
                fut.release()
                continue
            for (_, v), out in zip(group, outs, strict=True):
                finish(v, out)
            fut.release()
    except BaseException:
        client.cancel(list(futures))
        raise


def sweep(spec, *, scheduler: str | None = None, workers: int | None = None, client=None, journal=None,
          search=(), progress: Callable[[int, int], None] | None = None):
    """Run a sweep spec (dict or JSON text; see the module docstring) -> pandas.DataFrame, one row per run.

    Default: a local Dask cluster, one worker process per core (``workers`` to choose; 0: in this
    process); ``scheduler='tcp://host:8786'`` or ``client``: an existing cluster. Raises SweepError
    (nothing run) for a bad spec or variant.
    """
    plan = parse_spec(spec, search)
    rows = run_plan(plan, scheduler=scheduler, workers=workers, client=client, journal=journal, progress=progress)
    return to_frame(rows, plan.columns)
