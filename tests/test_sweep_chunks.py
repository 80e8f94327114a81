"""Sweeps that scale (issue 25 item 4): several runs per cluster task, rows identical to the serial path, a
lost chunk retried run by run."""
from __future__ import annotations

from pathlib import Path

import pytest

from app import sweeps

ROOT = Path(__file__).resolve().parents[1]
SPEC = {"base": str(ROOT / "presets" / "paper-section-vi.json"),
        "vary": {"mpc.R": [10, 50, 134, 1000], "coordination.scheme": ["hold", "exchange"], "duration": [0.5]}}
PLACE = ("run_wall_s", "wall_time_s", "worker")      # where and how long: the only columns allowed to differ


def test_chunk_size_by_hand():
    assert sweeps.chunk_size(32, 2) == 4                       # 8 tasks for 2 threads
    assert sweeps.chunk_size(7, 2) == 1                        # too few runs to share a task
    assert sweeps.chunk_size(10_000, 2) == sweeps.execution.CHUNK_MAX
    assert sweeps.chunk_size(100, 0) == 1                      # no worker known yet: one run per task
    assert sweeps.chunk_size(64, 4) == 4


@pytest.fixture(scope="module")
def one_thread():
    from distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0")
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in PLACE} for r in rows]


def test_chunked_rows_equal_the_serial_rows(one_thread, monkeypatch):
    """8 runs on 1 thread go as 4 tasks of 2 (each submitted task counted); every row, every column but
    the wall time and the worker, is the serial path's."""
    plan = sweeps.parse_spec(SPEC)
    assert sweeps.chunk_size(len(plan.variants), 1) == 2
    serial = sweeps.run_plan(plan, workers=0)
    tasks = []
    real = one_thread.submit
    monkeypatch.setattr(one_thread, "submit", lambda fn, *a, **k: tasks.append(fn.__name__) or real(fn, *a, **k))
    done = []
    chunked = sweeps.run_plan(plan, client=one_thread, progress=lambda d, n: done.append(d))
    assert tasks == ["run_chunk"] * 4
    assert done[-1] == 8
    assert _strip(chunked) == _strip(serial)
    assert {r["worker"] for r in chunked} != {sweeps.LOCAL}
    assert all(r["error"] is None for r in serial)
    assert len({r["final.e1_max"] for r in serial}) == 8      # the runs differ: equal rows say something
    one = sweeps.run_plan(plan, client=one_thread, chunk=1)   # one run per task, as before
    assert tasks[4:] == ["run_variant"] * 8 and _strip(one) == _strip(serial)


CALLS: dict[str, int] = {}


def flaky_run(preset_json: str, keep: bool = False):
    """run_variant whose task is lost the first time for each preset (a worker dying), then runs."""
    n = CALLS[preset_json] = CALLS.get(preset_json, 0) + 1
    if n == 1:
        raise OSError("worker lost (simulated)")
    return {"row": {"error": None, "attempt": n, "run_wall_s": 0.0, "worker": "w"}, "summary": {}, "result": None}


def test_a_lost_chunk_is_run_again_one_run_per_task(one_thread, monkeypatch, tmp_path):
    """A chunk whose task fails: its runs submitted again one per task (each within RETRIES); none lost, none
    journaled twice."""
    CALLS.clear()
    monkeypatch.setattr(sweeps.execution, "run_variant", flaky_run)
    plan = sweeps.parse_spec(SPEC)
    journal = tmp_path / "runs.jsonl"
    rows = sweeps.run_plan(plan, client=one_thread, chunk=4, journal=journal)
    assert all(r["error"] is None for r in rows)
    # per chunk: its first run lost the task (1 call); alone, each run fails once unless it was that first
    assert sorted(r["attempt"] for r in rows) == [2] * 8
    assert len(journal.read_text(encoding="utf-8").splitlines()) == 8


def test_the_local_cluster_runs_without_the_workers_profiler():
    """connect's local cluster: its worker processes do not sample their stacks and check their health
    seldom (QUIET_WORKERS, in the worker processes themselves); it is started and stopped here."""
    client, cluster = sweeps.connect(None, 1)
    try:
        client.wait_for_workers(1)
        got = client.run(lambda: {k: __import__("dask").config.get(k) for k in sweeps.execution.QUIET_WORKERS})
        assert list(got.values()) == [sweeps.execution.QUIET_WORKERS]
    finally:
        client.close()
        cluster.close()
