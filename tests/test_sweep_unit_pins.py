"""Pins for the sweep modules' survivors of the seeded mutation sample (issue 22; docs/SWEEPS.md "Mutation
testing"), each asserting what a user gets from the sweep, in this process (no cluster)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from app import sweeps

ROOT = Path(__file__).resolve().parents[1]
HOLD = ROOT / "presets" / "paper-hold.json"
TIMES = {"run_wall_s", "wall_time_s", "worker"}       # the columns that differ between two runs of one preset


def _null(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def _same(a, b) -> bool:
    """Equal, or both missing (the table holds a missing number as NaN, a row as None)."""
    return (_null(a) and _null(b)) or a == b


def test_sweep_in_this_process_is_the_table_of_the_plans_runs(tmp_path):
    spec = {"base": str(HOLD), "vary": {"mpc.R": [10, 1000], "duration": [0.3]}}
    df = sweeps.sweep(spec, workers=0, journal=tmp_path / "runs.jsonl")
    plan = sweeps.parse_spec(spec)
    rows = sweeps.run_plan(plan, workers=0)
    assert list(df.columns) == [c for c in plan.columns if c in df.columns] and len(df) == 2
    assert list(df["mpc.R"]) == [10, 1000] and list(df["run_id"]) == [v.run_id for v in plan.variants]
    for got, want in zip(df.to_dict("records"), rows, strict=True):
        assert {k for k in got if not _same(got[k], want.get(k))} <= TIMES
    assert df["error"].isna().all() and (df["final.shape_error"] > 0).all()
    # the journal holds both runs: a second sweep reads them back instead of running again
    assert set(sweeps.read_journal(tmp_path / "runs.jsonl")) == set(df["run_id"])


def test_a_list_index_out_of_range_names_the_valid_indices():
    # the paper-hold base has 5 followers: followers.7 is out of range, and the message says 0..4
    spec = {"base": str(HOLD), "vary": {"followers.7.pose": [[0, 0, 0]]}}
    with pytest.raises(sweeps.SweepError) as e:
        sweeps.parse_spec(spec)
    assert e.value.errors == ["vary.followers.7.pose: '7' is not an entry of followers, which has 5 "
                              "(0-based: 0..4)"]


def test_a_run_that_fails_by_itself_is_journaled_and_not_run_again(tmp_path, monkeypatch):
    # a run's own error (not the cluster's) is its result: journaled, so a resume does not run it again
    calls: list[str] = []

    def failing(preset_json, keep=False):
        calls.append(preset_json)
        return {"row": {"error": "LinAlgError: singular", "run_wall_s": 0.0, "worker": "local"},
                "summary": None, "result": None}
    monkeypatch.setattr(sweeps.execution, "run_variant", failing)
    plan = sweeps.parse_spec({"base": str(HOLD), "vary": {"mpc.R": [10, 1000], "duration": [0.2]}})
    journal = tmp_path / "runs.jsonl"
    rows = sweeps.run_plan(plan, workers=0, journal=journal)
    assert [r["error"] for r in rows] == ["LinAlgError: singular"] * 2 and len(calls) == 2
    assert {k: r["error"] for k, r in sweeps.read_journal(journal).items()} == \
        {v.run_id: "LinAlgError: singular" for v in plan.variants}
    again = sweeps.run_plan(plan, workers=0, journal=journal)
    assert len(calls) == 2 and [r["error"] for r in again] == ["LinAlgError: singular"] * 2


def test_the_plots_log_flags_take_true_or_false_and_nothing_else():
    vary = {"mpc.R": [10, 1000], "duration": [0.2]}
    plan = sweeps.parse_spec({"base": str(HOLD), "vary": vary,
                              "plot": {"x": "mpc.R", "y": "converged", "logx": True, "logy": False}})
    assert (plan.plot["logx"], plan.plot["logy"]) == (True, False)
    with pytest.raises(sweeps.SweepError) as e:
        sweeps.parse_spec({"base": str(HOLD), "vary": vary, "plot": {"x": "mpc.R", "y": "converged", "logy": "yes"}})
    assert e.value.errors == ['plot.logy: "yes" must be true or false']


def test_the_plans_spec_records_every_setting_with_its_default():
    # what sweep.json records (and a resume compares): the spec as run, defaults filled in
    spec = {"base": str(HOLD), "vary": {"mpc.R": [10]}, "samples": 2, "perturb": {"start_xy": 0.1}}
    assert sweeps.parse_spec(spec).spec == {"base": str(HOLD), "vary": {"mpc.R": [10]}, "samples": 2,
                                            "perturb": {"start_xy": 0.1, "start_theta": 0.0}, "seed": 0}


def test_a_spec_without_base_says_so():
    with pytest.raises(sweeps.SweepError) as e:
        sweeps.parse_spec({"vary": {"mpc.R": [10]}})
    assert e.value.errors == ["base: missing (the preset file the variants start from)"]


def test_without_a_client_run_plan_starts_its_own_cluster_and_stops_it(monkeypatch):
    # connect() stood in by a cluster of threads (a cluster of processes costs seconds to start): the rows
    # are the serial ones, and the cluster run_plan started is closed at the end
    from distributed import Client, LocalCluster
    started = []

    def threads(scheduler, workers):
        assert (scheduler, workers) == (None, 2)
        cluster = LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None)
        started.append((Client(cluster), cluster))
        return started[-1]
    monkeypatch.setattr(sweeps.execution, "connect", threads)
    plan = sweeps.parse_spec({"base": str(HOLD), "vary": {"mpc.R": [10, 1000], "duration": [0.2]}})
    rows = sweeps.run_plan(plan, workers=2)
    serial = sweeps.run_plan(plan, workers=0)
    assert len(started) == 1
    for got, want in zip(rows, serial, strict=True):
        assert {k for k in got if not _same(got[k], want.get(k))} <= TIMES
    client, cluster = started[0]
    assert client.status == "closed" and cluster.status.name == "closed"


def test_the_plan_keeps_its_base_preset_for_the_figures_title():
    from core.preset_io import read_preset
    base = sweeps.parse_spec({"base": str(HOLD), "vary": {"mpc.R": [10]}}).base
    assert base == read_preset(HOLD) and base.name == read_preset(HOLD).name != ""


def test_perturbed_poses_move_from_the_start_poses_by_the_seeded_draws():
    # start headings not zero, so that a heading moved by the draw differs from one set to it
    import numpy as np
    poses = np.array([[1.0, 2.0, 0.5], [-1.0, 0.0, -2.0], [0.0, 3.0, 3.0]])
    got = sweeps.perturb_poses(poses, 7, 0.1, 0.2)
    rng = np.random.default_rng(7)
    dxy, dth = rng.uniform(-0.1, 0.1, (3, 2)), rng.uniform(-0.2, 0.2, 3)
    np.testing.assert_array_equal(got, np.column_stack([poses[:, :2] + dxy, poses[:, 2] + dth]))
    assert np.all(np.abs(got - poses)[:, :2] <= 0.1) and np.all(np.abs(got - poses)[:, 2] <= 0.2)
    # whole-number start poses (as a JSON preset may give them) are moved the same way
    whole = np.array([[1, 2, 0], [-1, 0, 3]])
    np.testing.assert_array_equal(sweeps.perturb_poses(whole, 7, 0.1, 0.2),
                                  sweeps.perturb_poses(whole.astype(float), 7, 0.1, 0.2))


def test_connect_starts_a_local_cluster_of_one_thread_processes_on_this_machine_only():
    # one worker process on a 2-core machine: still one thread (a run is single-threaded numpy/numba), and
    # its servers listen on 127.0.0.1 only
    client, cluster = sweeps.connect(None, 1)
    try:
        threads = client.nthreads()
        assert list(threads.values()) == [1]
        assert all(addr.startswith("tcp://127.0.0.1:") for addr in threads)
        assert client.scheduler.address.startswith("tcp://127.0.0.1:")
        # the scheduler's HTTP server (health, dashboard) too: not on every interface
        http = cluster.scheduler.http_server._sockets.values()
        assert [sock.getsockname()[0] for sock in http] == ["127.0.0.1"]
    finally:
        client.close()
        cluster.close()


def test_a_relative_base_is_looked_for_in_each_search_folder_in_turn(tmp_path):
    from core.preset_io import read_preset
    got = sweeps.load_base("paper-hold.json", search=(tmp_path, HOLD.parent))
    assert got == read_preset(HOLD)
    with pytest.raises(sweeps.SweepError) as e:
        sweeps.load_base("no-such-preset.json", search=(tmp_path, HOLD.parent))
    assert all(ln.startswith("base (no-such-preset.json): ") for ln in e.value.errors)


def test_the_tables_columns_keep_the_plans_order_when_the_first_run_fails(monkeypatch):
    # the first run fails (its row: the error, no summary), the second runs: the table's columns are still
    # the plan's (summary columns before run_wall_s and worker), not the first row's order
    real = sweeps.execution.run_variant

    def first_fails(preset_json, keep=False):
        if json.loads(preset_json)["mpc"]["R"] == 10:
            return {"row": {"error": "RuntimeError: first", "run_wall_s": 0.0, "worker": "local"},
                    "summary": None, "result": None}
        return real(preset_json, keep)
    monkeypatch.setattr(sweeps.execution, "run_variant", first_fails)
    df = sweeps.sweep({"base": str(HOLD), "vary": {"mpc.R": [10, 1000], "duration": [0.2]}}, workers=0)
    plan = sweeps.parse_spec({"base": str(HOLD), "vary": {"mpc.R": [10, 1000], "duration": [0.2]}})
    assert list(df["error"].fillna("")) == ["RuntimeError: first", ""]
    assert list(df.columns) == plan.columns and plan.columns[-2:] == ["run_wall_s", "worker"]


def test_the_largest_number_of_samples_is_allowed():
    # samples = MAX_RUNS is within the limit: the only problem of this spec is the missing perturbation
    with pytest.raises(sweeps.SweepError) as e:
        sweeps.parse_spec({"base": str(HOLD), "samples": sweeps.MAX_RUNS})
    assert e.value.errors == [f"samples: {sweeps.MAX_RUNS} samples without perturb.start_xy or perturb.start_theta "
                              f"would be {sweeps.MAX_RUNS} identical runs; set a perturbation"]
