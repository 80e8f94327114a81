"""Sweep bugs of issue 22 item 4: a null vary value keeps its line in the plot's table (and the figure), the
journal is strict JSON whose non-finite numbers come back as they were, and a run lost by the cluster is
submitted again (a bounded number of times) instead of being recorded as failed."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from app import sweeps

ROOT = Path(__file__).resolve().parents[1]
LOSSY = ROOT / "presets" / "paper-lossy.json"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _strict(line: str):
    """json.loads that refuses NaN and Infinity (as JSON itself, and e.g. JavaScript's JSON.parse, do)."""
    def refuse(token):
        raise ValueError(f"not JSON: {token}")
    return json.loads(line, parse_constant=refuse)


# ---------------------------------------------------------------- a null vary value

def test_a_null_vary_value_is_a_line_of_its_own_in_the_table_and_the_figure(tmp_path):
    from app.sweeps.figure import sweep_figure
    plot = {"x": "network.loss", "y": "final.shape_error", "color": "network.range"}
    spec = {"base": str(LOSSY), "vary": {"network.range": [None, 1.2], "network.loss": [0.0, 0.3],
                                         "duration": [1.0]}, "plot": plot}
    plan = sweeps.parse_spec(spec)
    df = sweeps.to_frame(sweeps.run_plan(plan, workers=0), plan.columns)
    assert df["network.range"].isna().sum() == 2 and not df["error"].notna().any()
    t = sweeps.plot_table(df, plan.plot, plan.paths)
    lines = dict(list(t.groupby("line", sort=False)))
    assert set(lines) == {"network.range = null, duration = 1.0", "network.range = 1.2, duration = 1.0"}, t
    null = lines["network.range = null, duration = 1.0"]
    assert list(null["color"]) == ["null", "null"] and list(null["x"]) == [0.0, 0.3]
    # each point is the mean of its run's value (one sample): the rows of the null range, by loss
    want = df[df["network.range"].isna()].set_index("network.loss")[plan.plot["y"]]
    assert list(null["mean"]) == [want[0.0], want[0.3]] and list(null["n"]) == [1, 1]
    png = sweep_figure(t, plan.plot, 1, "null range")          # KeyError on nan before
    assert png.startswith(PNG_MAGIC)


def test_a_null_x_value_is_a_point_of_its_own():
    df = pd.DataFrame({"network.range": [None, None, 1.2, 1.2], "sample": [0, 1, 0, 1], "y": [1.0, 3.0, 5.0, 7.0]})
    t = sweeps.plot_table(df, {"x": "network.range", "y": "y", "color": None}, ["network.range"])
    assert list(t["x"]) == ["null", 1.2] and list(t["mean"]) == [2.0, 6.0] and list(t["runs"]) == [2, 2]


# ---------------------------------------------------------------- the journal

ROW = {"error": None, "final.shape_error": math.nan, "settling_time.1e-2": math.inf, "x": -math.inf,
       "y": np.float64("nan"), "z": 1.5, "converged": False, "name": "a {\"__float__\": text}", "run_wall_s": 0.1,
       "worker": "local"}


def test_the_journal_is_strict_json_and_gives_the_non_finite_numbers_back(tmp_path):
    path = tmp_path / "runs.jsonl"
    with open(path, "w", encoding="utf-8") as f:
        sweeps.journal._append(f, "abc", ROW)
        sweeps.journal._append(f, "def", {"error": None, "z": 2.0})
    lines = path.read_text(encoding="utf-8").splitlines()
    assert len(lines) == 2
    for ln in lines:
        _strict(ln)                          # raises on a NaN / Infinity token
    back = sweeps.read_journal(path)
    got = back["abc"]
    assert set(got) == set(ROW)
    assert math.isnan(got["final.shape_error"]) and math.isnan(got["y"])
    assert got["settling_time.1e-2"] == math.inf and got["x"] == -math.inf
    assert {k: got[k] for k in ("error", "z", "converged", "name", "run_wall_s", "worker")} == \
        {k: ROW[k] for k in ("error", "z", "converged", "name", "run_wall_s", "worker")}
    assert back["def"] == {"error": None, "z": 2.0}


def test_run_plan_journals_a_runs_non_finite_values_as_strict_json(tmp_path, monkeypatch):
    # a row with non-finite values (as a summary field that flatten does not reach would give) through run_plan
    spec = {"base": str(ROOT / "presets" / "paper-hold.json"), "vary": {"mpc.R": [10, 1000], "duration": [0.2]}}
    plan = sweeps.parse_spec(spec)
    monkeypatch.setattr(sweeps.execution, "run_variant",
                        lambda preset_json, keep=False: {"row": dict(ROW), "summary": {}, "result": None})
    journal = tmp_path / "runs.jsonl"
    sweeps.run_plan(plan, workers=0, journal=journal)
    lines = journal.read_text(encoding="utf-8").splitlines()
    assert len(lines) == 2
    assert all(math.isinf(_strict(ln)["row"]["settling_time.1e-2"]["__float__"] == "inf" and math.inf) for ln in lines)
    again = sweeps.run_plan(plan, workers=0, journal=journal)     # resumed: nothing runs, the rows are read back
    assert all(r["settling_time.1e-2"] == math.inf and math.isnan(r["final.shape_error"]) for r in again)


# ---------------------------------------------------------------- a lost worker's run is retried

@pytest.fixture(scope="module")
def threads_cluster():
    from distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None)
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()


CALLS: dict[str, int] = {}      # preset -> tasks run (module level: the cluster pickles a task's function by name)
FAILS = {"n": 0}


def flaky_run(preset_json: str, keep: bool = False):
    """run_variant whose task fails (as a lost worker's does: the error is the cluster's) the first FAILS["n"]
    times for each preset, then runs it."""
    n = CALLS[preset_json] = CALLS.get(preset_json, 0) + 1
    if n <= FAILS["n"]:
        raise OSError("worker lost (simulated)")
    return {"row": {"error": None, "attempt": n, "run_wall_s": 0.0, "worker": "w"}, "summary": {}, "result": None}


def _flaky(monkeypatch, fails: int) -> dict[str, int]:
    CALLS.clear()
    FAILS["n"] = fails
    monkeypatch.setattr(sweeps.execution, "run_variant", flaky_run)
    return CALLS


SPEC = {"base": str(ROOT / "presets" / "paper-hold.json"), "vary": {"mpc.R": [10, 100, 1000], "duration": [0.2]}}


def test_a_run_lost_by_the_cluster_is_submitted_again(threads_cluster, tmp_path, monkeypatch):
    calls = _flaky(monkeypatch, sweeps.RETRIES)
    plan = sweeps.parse_spec(SPEC)
    journal = tmp_path / "runs.jsonl"
    rows = sweeps.run_plan(plan, client=threads_cluster, journal=journal)
    assert [r["error"] for r in rows] == [None, None, None]
    assert [r["attempt"] for r in rows] == [sweeps.RETRIES + 1] * 3
    assert sorted(calls.values()) == [sweeps.RETRIES + 1] * 3
    assert len(sweeps.read_journal(journal)) == 3                  # journaled once they ran


def test_retries_are_bounded_and_the_row_then_says_why(threads_cluster, tmp_path, monkeypatch):
    calls = _flaky(monkeypatch, 10 ** 6)
    plan = sweeps.parse_spec(SPEC)
    journal = tmp_path / "runs.jsonl"
    rows = sweeps.run_plan(plan, client=threads_cluster, journal=journal)
    assert all(r["error"].startswith("cluster: OSError: worker lost") for r in rows)
    assert sorted(calls.values()) == [sweeps.RETRIES + 1] * 3
    assert sweeps.read_journal(journal) == {}                    # not journaled: a resume runs them again
