"""The command line, end to end through subprocesses (what a user types), plus in-process wiring checks."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pty_util import cli_on_a_terminal

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "presets"
PAPER = PRESETS / "paper-section-vi.json"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = ("trajectories.png", "velocities.png", "angular_velocities.png", "errors.png")
HEADER = "t,robot,x,y,theta,v,omega,e1,e2_z2,e2_z3"


def cli(*args, cwd=None, timeout=300):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("FORMATION_DESIGNER_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "app.cli", *map(str, args)], cwd=cwd or ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "out"
    p = cli("run", PAPER, "--out", out, "--duration", 30)
    return p, out


# ---------------------------------------------------------------- the paper's case

def test_paper_run_matches_published_numbers(paper_run):
    p, out = paper_run
    assert p.returncode == 0, p.stderr
    s = summary(out)
    assert s["converged"] is True and s["diverged"] is False
    assert s["followers"] == 5 and s["steps"] == 300
    assert s["spanning_tree"] is True
    assert s["final"]["shape_error"] < 5e-3          # NOTES: 1.9e-3 m
    assert 17.0 <= s["settling_time"]["1e-2"] <= 20.0  # NOTES: 18.3 s
    assert s["violations"] == 0
    assert s["max"]["v"] < 10
    for key in ("e1_max", "e2_max", "shape_error", "centroid_error", "heading_error"):
        assert key in s["final"]
    for key in ("v", "omega", "dv", "domega"):
        assert key in s["max"]
    assert {"method", "iterations", "rounds"} <= set(s["solver"])
    assert {"heading_loop_spectral_radius", "lateral_decay_rate"} <= set(s["analysis"])
    assert "wall_time_s" in s


def test_paper_run_summary_is_strict_json(paper_run):
    _, out = paper_run
    text = (out / "summary.json").read_text(encoding="utf-8")
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))


def test_paper_run_trajectory_csv(paper_run):
    _, out = paper_run
    lines = (out / "trajectory.csv").read_text(encoding="utf-8").splitlines()
    assert lines[0] == HEADER
    steps, M = 300, 5
    assert len(lines) - 1 == (steps + 1) * (M + 1)
    rows = list(csv.DictReader(lines))
    assert [r["robot"] for r in rows[:M + 1]] == ["L", "R1", "R2", "R3", "R4", "R5"]
    first_L, first_R1 = rows[0], rows[1]
    assert float(first_L["t"]) == 0 and float(first_L["x"]) == 3.5 and float(first_L["y"]) == 2.2
    assert float(first_L["v"]) == 0.4 and float(first_L["omega"]) == 0.2
    assert first_L["e1"] == first_L["e2_z2"] == first_L["e2_z3"] == ""
    assert (float(first_R1["x"]), float(first_R1["y"])) == (3.5, 2.5)
    assert all(first_R1[c] != "" for c in ("v", "omega", "e1", "e2_z2", "e2_z3"))
    last = rows[-(M + 1):]
    assert all(float(r["t"]) == pytest.approx(30.0) for r in last)
    assert all(r["v"] == "" and r["omega"] == "" for r in last)
    assert all(r["e1"] != "" for r in last[1:])


def test_paper_run_figures_are_pngs(paper_run):
    _, out = paper_run
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == PNG_MAGIC, name
        assert len(data) > 5000, name


def test_paper_run_prints_a_summary(paper_run):
    p, out = paper_run
    assert "CONVERGED" in p.stdout
    assert "shape error" in p.stdout and "1e-2" in p.stdout
    assert "violations: none" in p.stdout
    assert str(out) in p.stdout
    assert "Traceback" not in p.stderr


def test_default_out_dir_is_out_slash_stem(tmp_path):
    p = cli("run", PAPER, "--duration", 0.2, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "out" / "paper-section-vi" / "summary.json").is_file()


@pytest.mark.skipif(sys.platform == "win32", reason="needs a pseudo-terminal")
def test_progress_bar_on_a_terminal(tmp_path):
    out = tmp_path / "o"
    status, text = cli_on_a_terminal("run", str(PAPER), "--out", str(out), "--duration", "1")
    assert status == 0, text
    assert "10/10" in text and "step/s" in text and "100%" in text
    assert (out / "summary.json").is_file()


# ---------------------------------------------------------------- teaching presets

def test_hold_is_flagged_diverged_early(tmp_path):
    out = tmp_path / "o"
    p = cli("run", PRESETS / "paper-hold.json", "--out", out, "--duration", 8)
    assert p.returncode == 0, p.stderr
    s = summary(out)
    assert s["diverged"] is True and s["converged"] is False
    assert s["analysis"]["heading_loop_spectral_radius"] > 1
    assert "DIVERGED" in p.stdout and "DIVERGES" in p.stdout


@pytest.mark.slow
def test_hold_diverges_over_30_s(tmp_path):
    out = tmp_path / "o"
    p = cli("run", PRESETS / "paper-hold.json", "--out", out, "--duration", 30)
    assert p.returncode == 0, p.stderr
    s = summary(out)
    assert s["diverged"] is True and s["converged"] is False
    assert s["final"]["shape_error"] > 0.5
    assert s["settling_time"]["1e-2"] is None


def test_hold_r1000_converges(tmp_path):
    out = tmp_path / "o"
    p = cli("run", PRESETS / "paper-hold-r1000.json", "--out", out, "--duration", 30)
    assert p.returncode == 0, p.stderr
    s = summary(out)
    assert s["converged"] is True and s["scheme"] == "hold"
    assert s["final"]["shape_error"] < 5e-3           # NOTES: 2.3e-3 m
    assert 17.0 <= s["settling_time"]["1e-2"] <= 20.5  # NOTES: 18.7 s


def test_no_spanning_tree_runs_and_says_why(tmp_path):
    out = tmp_path / "o"
    p = cli("run", PRESETS / "no-spanning-tree.json", "--out", out, "--duration", 3)
    assert p.returncode == 0, p.stderr
    s = summary(out)
    assert s["spanning_tree"] is False
    assert s["analysis"]["unreachable_followers"] == [2, 5]
    assert s["converged"] is False
    assert "Spanning tree: NO" in p.stdout and "R2, R5" in p.stdout
    c = cli("check", PRESETS / "no-spanning-tree.json")
    assert c.returncode == 0, c.stderr
    assert "Spanning tree: NO" in c.stdout and "R2" in c.stdout and "R5" in c.stdout
    assert "singular" in c.stdout


def test_leader_straight_runs_and_says_why(tmp_path):
    out = tmp_path / "o"
    p = cli("run", PRESETS / "leader-straight.json", "--out", out, "--duration", 2)
    assert p.returncode == 0, p.stderr
    s = summary(out)
    assert s["analysis"]["lateral_decay_rate"] == 0
    assert s["converged"] is False
    assert "omega_L = 0" in p.stdout and "Assumption 1" in p.stdout


def test_exact_solver_option(tmp_path):
    out = tmp_path / "o"
    p = cli("run", PAPER, "--out", out, "--duration", 0.5, "--solver", "exact")
    assert p.returncode == 0, p.stderr
    s = summary(out)
    assert s["solver"]["method"] == "exact"
    g = tmp_path / "g"
    assert cli("run", PAPER, "--out", g, "--duration", 0.5).returncode == 0
    # DAQP's active-set iterations, not the GPNN's Euler steps; the same trajectory to the GPNN's accuracy
    assert s["solver"]["iterations"] != summary(g)["solver"]["iterations"]

    def rows(d):
        return np.array([[float(x) for x in r[2:5]] for r in list(csv.reader((d / "trajectory.csv").open()))[1:]])
    a, b = rows(out), rows(g)
    assert a.shape == b.shape and np.abs(a - b).max() < 1e-8
    assert "QPs as posed: every QP solved as posed" in p.stdout


def test_exact_solver_option_uses_daqp(tmp_path, monkeypatch):
    """In process: --solver exact routes every QP through core.solvers.solve_exact."""
    from app.cli import main
    from core import subqp
    calls = []
    real = subqp.solve_exact
    monkeypatch.setattr(subqp, "solve_exact", lambda qp: calls.append(qp.batch) or real(qp))
    assert main(["run", str(PAPER), "--out", str(tmp_path / "o"), "--duration", "0.3", "--solver", "exact"]) == 0
    assert len(calls) >= 2 * 3
    calls.clear()
    assert main(["run", str(PAPER), "--out", str(tmp_path / "g"), "--duration", "0.3"]) == 0
    assert calls == []


def test_grid_preset_few_steps(tmp_path):
    out = tmp_path / "o"
    p = cli("run", PRESETS / "swarm-tree-100.json", "--out", out, "--duration", 0.3)
    assert p.returncode == 0, p.stderr
    lines = (out / "trajectory.csv").read_text(encoding="utf-8").splitlines()
    assert len(lines) - 1 == 4 * 101
    assert all((out / n).read_bytes()[:8] == PNG_MAGIC for n in FIGURES)


def _fake_result(K=300, M=1000, seed=0):
    """A Result-shaped object (1000 followers x 300 steps) for the writers, without simulating."""
    import types

    from core import read_preset
    from core.scenario import Scenario
    rng = np.random.default_rng(seed)
    sc = Scenario.from_preset(read_preset(PRESETS / "swarm-tree-1000.json"))
    t = np.arange(K + 1) * 0.1
    lead = np.column_stack([3.5 + 2 * np.sin(0.2 * t), 4.2 - 2 * np.cos(0.2 * t), 0.2 * t])
    poses = lead[:, None, :] + np.concatenate([sc.offsets, np.zeros((M, 1))], axis=1)[None]
    poses = poses + 0.01 * rng.normal(size=poses.shape)
    err = np.exp(-0.2 * t)[:, None] * rng.normal(size=(K + 1, M))
    return types.SimpleNamespace(
        scenario=sc, t=t, poses=poses, leader=lead, e1=err, e2=np.stack([err, -err], axis=2),
        v=0.4 + 0.1 * rng.normal(size=(K, M)), omega=0.2 + 0.05 * rng.normal(size=(K, M)), steps=K)


def test_writers_handle_1000_followers():
    """The CSV and the figures of a 1000-follower run are whole (their speed is the bench's to measure: a
    timed test fails on a loaded machine)."""
    from app.outputs import figures
    from app.outputs import files as outputs
    r = _fake_result()
    text = outputs.trajectory_csv(r)
    lines = text.splitlines()
    assert lines[0] == HEADER and len(lines) - 1 == 301 * 1001
    assert lines[1].startswith("0,L,") and lines[1].endswith(",,,")
    assert lines[1002].startswith("0.1,R1000,") or lines[1001].startswith("0,R1000,")
    last = lines[-1].split(",")
    assert last[:2] == ["30", "R1000"] and last[5:7] == ["", ""] and "" not in last[2:5] + last[7:]
    pngs = figures.all_figures(r)
    assert all(b[:8] == PNG_MAGIC for b in pngs.values())


def test_csv_blanks_non_finite_cells():
    import numpy as np

    from app.outputs import files as outputs
    r = _fake_result(K=3, M=1000)
    r.poses[2, 4, 1] = np.nan
    r.e2[1, 0, :] = np.inf
    rows = outputs.trajectory_csv(r).splitlines()
    row = rows[1 + 2 * 1001 + 5].split(",")
    assert row[1] == "R5" and row[3] == "" and row[2] != ""
    row = rows[1 + 1 * 1001 + 1].split(",")
    assert row[1] == "R1" and row[8] == "" and row[9] == ""


def test_summary_json_nan_becomes_null():
    from app.outputs import files as outputs
    text = outputs.summary_text({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": {"d": None}}


# ---------------------------------------------------------------- check

def test_check_valid_preset():
    p = cli("check", PAPER)
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert "valid preset" in out
    assert "Spanning tree: yes" in out
    assert "Eigenvalues of F" in out and "0.2451" in out
    assert "Q = 10000" in out and "R = 10" in out and "'exchange'" in out
    assert "Heading loop" in out and "Lateral errors" in out


def test_check_invalid_preset(tmp_path):
    d = json.loads(PAPER.read_text())
    d["mpc"]["Nu"] = 5
    d["leader"]["v"] = "fast"
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(d))
    p = cli("check", f)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert any(ln.strip().startswith("mpc:") and "Nu" in ln for ln in lines)
    assert any(ln.strip().startswith("leader.v:") for ln in lines)


# ---------------------------------------------------------------- --force

def test_no_overwrite_without_force(tmp_path):
    out = tmp_path / "o"
    p = cli("run", PAPER, "--out", out, "--duration", 0.3)
    assert p.returncode == 0, p.stderr
    before = {f.name: (f.stat().st_mtime_ns, f.read_bytes()) for f in out.iterdir()}
    assert set(before) >= {"summary.json", "trajectory.csv", *FIGURES}
    p2 = cli("run", PAPER, "--out", out, "--duration", 0.3)
    assert p2.returncode == 2
    assert str(out) in p2.stderr and "--force" in p2.stderr
    assert "Traceback" not in p2.stderr
    after = {f.name: (f.stat().st_mtime_ns, f.read_bytes()) for f in out.iterdir()}
    assert after == before
    p3 = cli("run", PAPER, "--out", out, "--duration", 0.5, "--force")
    assert p3.returncode == 0, p3.stderr
    assert summary(out)["steps"] == 5
    assert not [f for f in out.iterdir() if f.name.endswith(".tmp")]


def test_out_is_a_file(tmp_path):
    f = tmp_path / "taken"
    f.write_text("x")
    p = cli("run", PAPER, "--out", f, "--duration", 0.5)
    assert p.returncode == 2 and "not a folder" in p.stderr and "Traceback" not in p.stderr
    assert f.read_text() == "x"


# ---------------------------------------------------------------- bad input

def _paper() -> dict:
    return json.loads(PAPER.read_text(encoding="utf-8"))


def _case_text(name: str):
    """(file bytes or None, extra CLI args, text the message must contain)."""
    d = _paper()
    if name == "missing":
        return None, [], "does not exist"
    if name == "bad_json":
        return b'{"schema_version": 1, "name": ', [], "invalid JSON"
    if name == "not_utf8":
        return b'{"name": "\xff\xfe caf\xe9"}', [], "UTF-8"
    if name == "top_level_list":
        return b"[1, 2, 3]", [], "JSON object"
    if name == "A_shape":
        d["graph"]["A"] = d["graph"]["A"][:4]
        return json.dumps(d).encode(), [], "graph.A"
    if name == "A_row_shape":
        d["graph"]["A"][2] = [0, 1]
        return json.dumps(d).encode(), [], "graph.A.2"
    if name == "pose_shape":
        d["followers"][1]["pose"] = [1.0, 2.0]
        return json.dumps(d).encode(), [], "followers.1.pose"
    if name == "nan_literal":
        text = json.dumps(d, indent=2).replace('"v": 0.4', '"v": NaN')
        assert "NaN" in text
        return text.encode(), [], "leader.v"
    if name == "negative_weight":
        d["graph"]["A"][0][2] = -1
        return json.dumps(d).encode(), [], "graph.A.0.2"
    if name == "nu_gt_n":
        d["mpc"]["Nu"] = 4
        return json.dumps(d).encode(), [], "mpc"
    if name == "unknown_key":
        d["leader"]["colour"] = "red"
        return json.dumps(d).encode(), [], "leader.colour"
    if name == "schema_version_2":
        d["schema_version"] = 2
        return json.dumps(d).encode(), [], "schema_version"
    if name == "duration_in_file":
        d["duration"] = -1
        return json.dumps(d).encode(), [], "duration"
    if name == "duration_arg_negative":
        return json.dumps(d).encode(), ["--duration", "-1"], "--duration"
    if name == "duration_arg_nan":
        return json.dumps(d).encode(), ["--duration", "nan"], "--duration"
    if name == "duration_arg_huge":
        return json.dumps(d).encode(), ["--duration", "1e12"], "--duration"
    if name == "duration_arg_text":
        return json.dumps(d).encode(), ["--duration=abc"], "--duration"
    if name == "solver_arg":
        return json.dumps(d).encode(), ["--solver", "magic"], "--solver"
    raise KeyError(name)


BAD = ["missing", "bad_json", "not_utf8", "top_level_list", "A_shape", "A_row_shape", "pose_shape",
       "nan_literal", "negative_weight", "nu_gt_n", "unknown_key", "schema_version_2", "duration_in_file",
       "duration_arg_negative", "duration_arg_nan", "duration_arg_huge", "duration_arg_text", "solver_arg"]


@pytest.mark.parametrize("case", BAD)
def test_bad_input_run(tmp_path, case):
    data, extra, needle = _case_text(case)
    f = tmp_path / "preset.json"
    if data is not None:
        f.write_bytes(data)
    out = tmp_path / "out"
    p = cli("run", f, "--out", out, *extra)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert needle in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout
    assert not out.exists()
    assert p.stdout == ""


@pytest.mark.parametrize("case", [c for c in BAD if not c.startswith(("duration_arg", "solver_arg"))])
def test_bad_input_check(tmp_path, case, capsys):
    """Same files through 'check', in process (fast): exit 2, the field named, nothing on stdout."""
    from app.cli import main
    data, _, needle = _case_text(case)
    f = tmp_path / "preset.json"
    if data is not None:
        f.write_bytes(data)
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr()
    assert needle in err.err and "Traceback" not in err.err
    assert err.out == ""


def test_too_many_robot_steps(tmp_path):
    out = tmp_path / "out"
    p = cli("run", PRESETS / "swarm-tree-1000.json", "--out", out, "--duration", 90000)
    assert p.returncode == 2 and "--duration" in p.stderr and "robot-steps" in p.stderr
    assert "Traceback" not in p.stderr and not out.exists()


def test_preset_is_a_device(tmp_path):
    out = tmp_path / "out"
    p = cli("run", "/dev/zero", "--out", out, timeout=30)
    assert p.returncode == 2 and "regular file" in p.stderr and not out.exists()


def test_out_below_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    p = cli("run", PAPER, "--out", f / "sub", "--duration", 0.2)
    assert p.returncode == 2 and "not a folder" in p.stderr and "Traceback" not in p.stderr


def test_preset_is_a_folder(tmp_path):
    out = tmp_path / "out"
    p = cli("run", tmp_path, "--out", out)
    assert p.returncode == 2 and "folder" in p.stderr and "Traceback" not in p.stderr
    assert not out.exists()


def test_unknown_command_and_missing_argument():
    p = cli("fly")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    p = cli("run")
    assert p.returncode == 2 and "PRESET" in p.stderr


def test_serve_validates_preset_first(tmp_path):
    p = cli("serve", tmp_path / "nope.json")
    assert p.returncode == 2 and "does not exist" in p.stderr and "Traceback" not in p.stderr
    p = cli("serve", "--port", "99999")
    assert p.returncode == 2 and "--port" in p.stderr


# ---------------------------------------------------------------- wiring of serve and bench (in process)

@pytest.fixture
def fake_modules(monkeypatch):
    import types

    import app
    import app.outputs.animation  # noqa: F401  (the parser's --gif options import it, and it imports app.gui.look:
    #                                   loaded now, before app.gui is faked, whatever ran before this test)
    calls = {}

    def serve(preset_path, host="127.0.0.1", port=8080, processes=1, lecture=False, classroom=None):
        calls["serve"] = (preset_path, host, port)
        calls["classroom"] = classroom
        calls["processes"] = processes
        calls["lecture"] = lecture
        return 0

    def bench_main(argv):
        calls["bench"] = list(argv)
        return 0

    gui = types.ModuleType("app.gui")
    gui.serve = serve
    bench = types.ModuleType("app.bench")
    bench.main = bench_main
    for name, mod in (("gui", gui), ("bench", bench)):
        monkeypatch.setitem(sys.modules, f"app.{name}", mod)
        monkeypatch.setattr(app, name, mod, raising=False)
    return calls


def test_bare_command_serves(fake_modules):
    from app.cli import main
    assert main([]) == 0
    assert fake_modules["serve"] == (None, "127.0.0.1", 8080)
    from app.cli.parser import default_processes
    assert fake_modules["processes"] == default_processes() >= 1


def test_serve_processes_option(fake_modules, capsys):
    # guards: --processes K reaches gui.serve (default: the cores); K outside 1..64 is bad input, no server
    from app.cli import main
    assert main(["serve", "--processes", "1"]) == 0 and fake_modules["processes"] == 1
    assert main(["serve", "--processes", "3"]) == 0 and fake_modules["processes"] == 3
    fake_modules.clear()
    for bad in ("0", "two", "65"):
        with pytest.raises(SystemExit) as e:      # argparse's error: usage and message, exit 2
            main(["serve", "--processes", bad])
        assert e.value.code == 2
        assert "--processes" in capsys.readouterr().err and "serve" not in fake_modules


def test_serve_lecture_option(fake_modules, capsys):
    # guards: --lecture reaches gui.serve in one process; with --processes K > 1 it is bad input, no server
    from app.cli import main
    assert main(["serve", "--lecture"]) == 0
    assert fake_modules["lecture"] is True and fake_modules["processes"] == 1
    assert main(["serve"]) == 0 and fake_modules["lecture"] is False
    fake_modules.clear()
    assert main(["serve", "--lecture", "--processes", "2"]) == 2
    err = capsys.readouterr().err
    assert "--processes" in err and "--lecture" in err and "serve" not in fake_modules


def test_serve_with_preset(fake_modules):
    from app.cli import main
    assert main(["serve", str(PAPER), "--host", "0.0.0.0", "--port", "9000"]) == 0
    assert fake_modules["serve"] == (str(PAPER), "0.0.0.0", 9000)


def test_bench_passes_arguments(fake_modules):
    from app.cli import main
    assert main(["bench", "--json", "x.json", "--quick"]) == 0
    assert fake_modules["bench"] == ["--json", "x.json", "--quick"]
