"""Sweeps: the spec and its errors, rows equal to direct runs (on a real Dask scheduler and two workers
started as a user would), failing runs as rows, resume after an interruption, the plot's intervals."""
from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pty_util import cli_on_a_terminal

from app import cli
from app import sweeps
from core.preset_io import read_preset

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "presets"
HOLD = PRESETS / "paper-hold.json"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TIMES = {"wall_time_s", "run_wall_s", "worker"}      # the columns that differ between two runs of one preset


def _spec(**over) -> dict:
    spec = {"base": str(HOLD),
            "vary": {"mpc.R": [10, 1000], "coordination.scheme": ["hold", "exchange"], "duration": [4.0]}}
    spec.update(over)
    return spec


def _write(tmp_path: Path, spec: dict, name="spec.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(spec), encoding="utf-8")
    return p


def _direct(preset_json: str, folder: Path) -> dict:
    """The flat summary of a direct `formation-designer run` of a preset (through the CLI's main)."""
    folder.mkdir(parents=True)
    (folder / "preset.json").write_text(preset_json, encoding="utf-8")
    assert cli.main(["run", str(folder / "preset.json"), "--out", str(folder / "out")]) == 0
    return sweeps.flatten(json.loads((folder / "out" / "summary.json").read_text(encoding="utf-8")))


def _same(a, b) -> bool:
    missing = (a is None or (isinstance(a, float) and math.isnan(a)))
    return (b is None or (isinstance(b, float) and math.isnan(b))) if missing else a == b


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask() -> list[str]:
    exe = Path(sys.executable).parent / "dask"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "dask"]


# ---------------------------------------------------------------- a real cluster

@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1 (free ports), as a user starts them."""
    log = tmp_path_factory.mktemp("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    procs = [subprocess.Popen([*_dask(), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard", "--dashboard-address", "127.0.0.1:0"], env=env,
                              stdout=open(log / "s.log", "w"), stderr=subprocess.STDOUT)]
    for i in range(2):
        procs.append(subprocess.Popen([*_dask(), "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                                       "--no-dashboard", "--name", f"w{i}"], env=env,
                                      stdout=open(log / f"w{i}.log", "w"), stderr=subprocess.STDOUT))
    from distributed import Client
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                client = Client(address, timeout="5s")
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        client.wait_for_workers(2, timeout=60)
        yield address, client
        client.close()
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_sweep_on_a_dask_cluster_equals_direct_runs(cluster, tmp_path):
    address, client = cluster
    spec = _spec(vary={"mpc.R": [10, 1000], "coordination.scheme": ["hold", "exchange"], "duration": [4.0],
                       "followers.2.offset": [[0.14694631307311828, -0.20225424859373686], [0.2, -0.25]]},
                 plot={"x": "mpc.R", "y": "final.shape_error", "color": "coordination.scheme", "logx": True})
    out = tmp_path / "out"
    assert cli.main(["sweep", str(_write(tmp_path, spec)), "--out", str(out), "--scheduler", address]) == 0
    df = pd.read_parquet(out / "results.parquet")
    plan = sweeps.parse_spec(spec)
    assert len(df) == len(plan.variants) == 8
    workers = set(client.scheduler_info()["workers"])
    assert set(df["worker"]) <= workers                  # run by the cluster's workers, not here
    assert df["error"].isna().all()
    for i, v in enumerate(plan.variants):
        row = df.iloc[i].to_dict()
        assert row["run_id"] == v.run_id
        assert row["mpc.R"] == v.values["mpc.R"] and row["coordination.scheme"] == v.values["coordination.scheme"]
        assert json.loads(row["followers.2.offset"]) == v.values["followers.2.offset"]
        assert json.loads(v.preset_json)["followers"][2]["offset"] == v.values["followers.2.offset"]
        direct = _direct(v.preset_json, tmp_path / f"direct{i}")
        for k, x in direct.items():
            if k not in TIMES:
                assert _same(row[k], x), (i, k, row[k], x)
    # the two schemes and R values really differ (hold at R = 10 grows, at R = 1000 it does not)
    assert df["scheme"].tolist() == [v.values["coordination.scheme"] for v in plan.variants]
    assert df.loc[(df["mpc.R"] == 10) & (df["scheme"] == "hold"), "analysis.heading_loop_spectral_radius"].gt(1).all()
    assert df.loc[(df["mpc.R"] == 1000) & (df["scheme"] == "hold"), "analysis.heading_loop_spectral_radius"].lt(1).all()
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == list(df.columns)
    assert np.allclose(csv["final.shape_error"], df["final.shape_error"], rtol=1e-15)
    assert (out / "sweep.png").read_bytes().startswith(PNG_MAGIC)
    info = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    assert info["spec"] == plan.spec and info["where"] == address and info["versions"]["distributed"]
    assert not (out / "runs").exists()                   # only with --keep-runs
    # every worker warmed the engine (import + compiled kernels) once, when it joined, and not again
    assert set(client.run(lambda: sweeps.execution._WARM["count"]).values()) == {1}


def test_scheduler_that_does_not_answer(tmp_path):
    out = tmp_path / "out"
    rc = cli.main(["sweep", str(_write(tmp_path, _spec())), "--out", str(out),
                   "--scheduler", f"tcp://127.0.0.1:{_free_port()}"])
    assert rc == 2 and not out.exists()


def test_local_cluster_default_path(tmp_path):
    """Without --scheduler: a local cluster of worker processes, started and stopped by the command."""
    out = tmp_path / "out"
    spec = _spec(vary={"mpc.R": [1000], "coordination.scheme": ["hold", "exchange"], "duration": [2.0]})
    assert cli.main(["sweep", str(_write(tmp_path, spec)), "--out", str(out), "--workers", "1"]) == 0
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 2 and df["worker"].str.startswith("tcp://127.0.0.1:").all()
    assert json.loads((out / "sweep.json").read_text())["where"] == "local cluster of 1 workers"


# ---------------------------------------------------------------- spec validation

@pytest.mark.parametrize("change, words", [
    ({"vary": {"mpc.RR": [1, 2]}}, ["vary.mpc.RR", "'RR' is not a field of mpc"]),
    ({"vary": {"mpc.R": [10, -1]}}, ["variant mpc.R = -1", "mpc.R:", "greater than or equal"]),
    ({"vary": {"mpc.N": [3], "mpc.Nu": [2, 4]}}, ["variant mpc.N = 3, mpc.Nu = 4", "must not exceed N"]),
    ({"vary": {"followers.7.offset": [[0, 0]]}}, ["vary.followers.7.offset", "has 5"]),
    ({"vary": {"coordination.scheme": ["hold", "swap"]}}, ["variant coordination.scheme = \"swap\"",
                                                           "coordination.scheme"]),
    ({"vary": {"mpc.R.x": [1]}}, ["vary.mpc.R.x", "single value"]),
    ({"vary": {"mpc.R": {"linspace": [1, 2]}}}, ["vary.mpc.R.linspace", "[a, b, n]"]),
    ({"vary": {"mpc.R": {"logspace": [1, 2, 2.5]}}}, ["vary.mpc.R.logspace", "n = 2.5"]),
    ({"vary": {"mpc.R": []}}, ["vary.mpc.R", "empty"]),
    ({"samples": 4}, ["samples", "identical runs"]),
    ({"samples": 2, "perturb": {"start_xy": -1}}, ["perturb.start_xy", ">= 0"]),
    ({"perturb": {"xy": 1}}, ["perturb.xy", "unknown key"]),
    ({"seed": -3}, ["seed"]),
    ({"colour": 1}, ["colour: unknown key"]),
    ({"base": str(PRESETS / "nope.json")}, ["base", "does not exist"]),
    ({"plot": {"x": "mpc.Q", "y": "converged"}}, ["plot.x", "'mpc.Q' is not one of the vary paths"]),
    ({"plot": {"x": "mpc.R", "y": "speed"}}, ["plot.y", "'speed' is not a column"]),
])
def test_spec_errors_name_the_path_and_value(change, words):
    with pytest.raises(sweeps.SweepError) as e:
        sweeps.parse_spec(_spec(**change))
    text = "\n".join(e.value.errors)
    for w in words:
        assert w in text, text


def test_cli_bad_spec_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    rc = cli.main(["sweep", str(_write(tmp_path, _spec(vary={"mpc.R": [10, 0]}))), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists()
    assert "invalid sweep" in err and "variant mpc.R = 0: mpc.R:" in err
    assert cli.main(["sweep", str(tmp_path / "missing.json"), "--out", str(out)]) == 2
    (tmp_path / "junk.json").write_text("{not json", encoding="utf-8")
    assert cli.main(["sweep", str(tmp_path / "junk.json"), "--out", str(out)]) == 2
    with pytest.raises(SystemExit) as e:            # argparse's own errors: usage, exit 2
        cli.main(["sweep", str(_write(tmp_path, _spec())), "--out", str(out), "--workers", "-1"])
    assert e.value.code == 2 and not out.exists()


def test_grid_values_paths_and_plot_group():
    plan = sweeps.parse_spec(_spec(vary={"mpc.R": {"logspace": [1, 3, 3]}, "coordination.scheme": ["hold", "exchange"],
                                         "graph.A.0.2": {"linspace": [0.5, 1.5, 2]}},
                                   plot={"x": "mpc.R", "y": "settling_time"}))
    assert [(v.values["mpc.R"], v.values["coordination.scheme"], v.values["graph.A.0.2"]) for v in plan.variants] == [
        (r, s, a) for r in (10.0, 100.0, 1000.0) for s in ("hold", "exchange") for a in (0.5, 1.5)]
    for v in plan.variants:
        p = json.loads(v.preset_json)
        assert p["mpc"]["R"] == v.values["mpc.R"] and p["graph"]["A"][0][2] == v.values["graph.A.0.2"]
        assert v.run_id == sweeps.run_id(v.preset_json)
    assert len({v.run_id for v in plan.variants}) == 12
    assert plan.plot["y"] == "settling_time.1e-2"          # a group stands for its first column
    # the base unchanged at its own values: the variant is the base preset itself
    same = sweeps.parse_spec(_spec(vary={"mpc.R": [10.0]}))
    assert same.variants[0].preset_json == read_preset(HOLD).to_json()


def test_samples_perturb_the_start_poses_from_the_seed():
    spec = _spec(vary={"mpc.R": [10, 1000]}, samples=3, perturb={"start_xy": 0.05, "start_theta": 0.1}, seed=7)
    plan = sweeps.parse_spec(spec)
    base = np.array([f.pose for f in read_preset(HOLD).followers])
    assert [(v.values["mpc.R"], v.sample) for v in plan.variants] == [(r, s) for r in (10, 1000) for s in range(3)]
    poses = {}
    for v in plan.variants:
        p = np.array([f["pose"] for f in json.loads(v.preset_json)["followers"]])
        d = p - base
        assert np.abs(d[:, :2]).max() <= 0.05 and np.abs(d[:, 2]).max() <= 0.1 and np.abs(d).min() > 0
        # reproducible from the recorded seed alone, with numpy's generator as documented
        rng = np.random.default_rng(v.sample_seed)
        assert np.array_equal(d[:, :2], (base[:, :2] + rng.uniform(-0.05, 0.05, (5, 2))) - base[:, :2])
        assert v.sample_seed == sweeps.sample_seed(7, v.sample)
        poses.setdefault(v.sample, []).append(p)
    for ps in poses.values():
        assert np.array_equal(ps[0], ps[1])               # the same starts at every grid point
    assert not np.array_equal(poses[0][0], poses[1][0])
    other = sweeps.parse_spec({**spec, "seed": 8})
    assert other.variants[0].preset_json != plan.variants[0].preset_json


# ---------------------------------------------------------------- failing runs, resume, keep-runs

def _serial(tmp_path, spec, out, *extra) -> int:
    return cli.main(["sweep", str(_write(tmp_path, spec)), "--out", str(out), "--workers", "0", *extra])


def test_a_failing_run_is_a_row_with_its_error(tmp_path, monkeypatch):
    real = sweeps.simulate_preset

    def flaky(preset_json, backend="auto"):
        if json.loads(preset_json)["mpc"]["R"] == 1000 and backend == "auto":
            raise np.linalg.LinAlgError("singular matrix in the test")
        return real(preset_json, backend)
    monkeypatch.setattr(sweeps.runs, "simulate_preset", flaky)
    out = tmp_path / "out"
    assert _serial(tmp_path, _spec(), out) == 0
    df = pd.read_csv(out / "results.csv")
    bad = df["mpc.R"] == 1000
    assert bad.sum() == 2 and (df.loc[bad, "error"] == "LinAlgError: singular matrix in the test").all()
    assert df.loc[bad, "converged"].isna().all()
    assert df.loc[~bad, "error"].isna().all() and df.loc[~bad, "steps"].eq(40).all()
    assert (df["worker"] == "local").all()


def test_interrupted_sweep_resumes_where_it_stopped(tmp_path, monkeypatch):
    spec = _spec(vary={"mpc.R": [10, 100, 1000], "coordination.scheme": ["hold", "exchange"], "duration": [2.0]})
    real = sweeps.simulate_preset
    calls: list[float] = []

    def interrupted(preset_json, backend="auto"):
        if backend == "auto":
            if len(calls) == 3:
                raise KeyboardInterrupt
            calls.append(json.loads(preset_json)["mpc"]["R"])
        return real(preset_json, backend)
    monkeypatch.setattr(sweeps.runs, "simulate_preset", interrupted)
    out = tmp_path / "out"
    assert _serial(tmp_path, spec, out, "--keep-runs") == 130
    assert len(sweeps.read_journal(out / "runs.jsonl")) == 3 and not (out / "results.csv").exists()

    again: list[float] = []

    def counting(preset_json, backend="auto"):
        if backend == "auto":
            again.append(json.loads(preset_json)["mpc"]["R"])
        return real(preset_json, backend)
    monkeypatch.setattr(sweeps.runs, "simulate_preset", counting)
    assert _serial(tmp_path, spec, out, "--keep-runs") == 0
    assert len(again) == 3                                # only the three runs not done before
    resumed = pd.read_csv(out / "results.csv")
    fresh_out = tmp_path / "fresh"
    assert _serial(tmp_path, spec, fresh_out) == 0
    fresh = pd.read_csv(fresh_out / "results.csv")
    keep = [c for c in fresh.columns if c not in TIMES]
    pd.testing.assert_frame_equal(resumed[keep], fresh[keep])
    # --keep-runs: each run's files, and the summary there is the row's
    for _, row in resumed.iterrows():
        folder = out / "runs" / row["run_id"]
        assert {p.name for p in folder.iterdir()} >= {"preset.json"}
    assert not (fresh_out / "runs").exists()
    # a different spec in the same folder needs --force
    other = {**spec, "seed": 1}
    assert _serial(tmp_path, other, out) == 2
    assert pd.read_csv(out / "results.csv").equals(resumed)
    assert _serial(tmp_path, other, out, "--force") == 0
    assert not (out / "runs").exists()


def test_keep_runs_files_equal_the_row(tmp_path):
    out = tmp_path / "out"
    spec = _spec(vary={"mpc.R": [1000], "duration": [1.0]})
    assert _serial(tmp_path, spec, out, "--keep-runs") == 0
    row = pd.read_parquet(out / "results.parquet").iloc[0]
    folder = out / "runs" / row["run_id"]
    s = sweeps.flatten(json.loads((folder / "summary.json").read_text()))
    assert all(_same(row[k], x) for k, x in s.items() if k not in TIMES)
    traj = (folder / "trajectory.csv").read_text().splitlines()
    assert traj[0].startswith("t,robot,x") and len(traj) == 1 + 11 * 6
    assert sweeps.run_id((folder / "preset.json").read_text()) == row["run_id"]


# ---------------------------------------------------------------- the plot's numbers

def test_plot_table_intervals_against_closed_forms():
    df = pd.DataFrame({"mpc.R": [1, 1, 1, 1, 2, 2, 2], "y": [1.0, 2.0, 3.0, None, 5.0, 5.0, 5.0],
                       "ok": [True] * 4 + [True, False, True]})
    t = sweeps.plot_table(df, {"x": "mpc.R", "y": "y", "color": None})
    a = t[t["x"] == 1].iloc[0]
    # mean 2, sd 1, n 3: half-width t_{0.975, 2} / sqrt(3) = 4.302652729749464 / 1.7320508
    assert a["n"] == 3 and a["runs"] == 4 and a["mean"] == 2.0
    assert a["hi"] - 2.0 == pytest.approx(4.302652729749464 / math.sqrt(3), rel=1e-12)
    b = t[t["x"] == 2].iloc[0]
    assert b["lo"] == b["hi"] == 5.0
    f = sweeps.plot_table(df, {"x": "mpc.R", "y": "ok", "color": None}).iloc[0]
    # Wilson with p = 1, n = 4: lower end n / (n + z^2)
    assert f["mean"] == 1.0 and f["hi"] == pytest.approx(1.0)
    assert f["lo"] == pytest.approx(4 / (4 + 1.959963984540054 ** 2), rel=1e-12)


def test_plot_lines_keep_the_other_varied_values_apart():
    df = pd.DataFrame({"mpc.R": [1, 2, 1, 2], "duration": [30.0, 30.0, 120.0, 120.0], "y": [1.0, 2.0, 10.0, 20.0],
                       "coordination.scheme": ["hold"] * 4})
    t = sweeps.plot_table(df, {"x": "mpc.R", "y": "y", "color": "coordination.scheme"},
                          ["mpc.R", "coordination.scheme", "duration"])
    assert t["line"].tolist() == ["coordination.scheme = hold, duration = 30.0"] * 2 + [
        "coordination.scheme = hold, duration = 120.0"] * 2
    assert t["mean"].tolist() == [1.0, 2.0, 10.0, 20.0]          # not averaged over the durations
    from app.sweeps.figure import sweep_figure
    assert sweep_figure(t, {"x": "mpc.R", "y": "y", "color": "coordination.scheme", "logy": True}, 1,
                        "t").startswith(PNG_MAGIC)


@pytest.mark.skipif(sys.platform == "win32", reason="needs a pseudo-terminal")
def test_progress_bar_with_time_left_on_a_terminal(tmp_path):
    spec = _write(tmp_path, _spec(vary={"mpc.R": [10, 100, 1000], "duration": [1.0]}))
    out = tmp_path / "o"
    status, text = cli_on_a_terminal("sweep", str(spec), "--out", str(out), "--workers", "0")
    assert status == 0, text
    assert "sweep:" in text and "3/3" in text and "100%" in text and "<00:00" in text   # done / total, time left
    assert "run" in text and (out / "results.csv").is_file()


def test_every_run_failing_still_gives_the_table(tmp_path, monkeypatch, capsys):
    def broken(preset_json, backend="auto"):
        raise RuntimeError("engine broken in the test")
    monkeypatch.setattr(sweeps.runs, "simulate_preset", broken)
    out = tmp_path / "out"
    spec = _spec(plot={"x": "mpc.R", "y": "converged"})
    assert _serial(tmp_path, spec, out) == 0
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 4 and (df["error"] == "RuntimeError: engine broken in the test").all()
    assert not (out / "sweep.png").exists() and "no sweep.png" in capsys.readouterr().err
