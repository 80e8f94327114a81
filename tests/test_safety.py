"""Robots with bodies (core.safety): contacts measured against brute force and closed forms, the safety
filter's QPs against the exact solver, its guarantee, the bundled presets' trajectory.csv, neutral values."""
from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core import PresetError, Simulation, load_preset, parse_preset, safety_kernels, scenario_from_dict, simulate
from core.analysis import analyze
from core.metrics import summarize
from core.qp import kkt_residual
from core.safety import SafetyFilter, contacts
from core.solvers import solve_exact

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "presets"
PAPER = json.loads((PRESETS / "paper-section-vi.json").read_text())


def paper(safety=None, **changes) -> dict:
    d = json.loads(json.dumps(PAPER))
    if safety is not None:
        d["safety"] = safety
    d.update(changes)
    return d


def run(d):
    sc = scenario_from_dict(d)
    return sc, simulate(sc)


# ---------------------------------------------------------------- neutral values

RESULT_ARRAYS = ("t", "poses", "leader", "z", "zL", "e1", "e2", "v", "omega", "iterations", "rounds", "residual")


def test_no_section_avoid_off_and_nobody_near_leave_the_run_bit_for_bit():
    _, base = run(paper())
    _, off = run(paper({"radius": 0.05, "avoid": False, "obstacles": [{"center": [3.5, 6.45], "radius": 0.08}]}))
    _, tiny = run(paper({"radius": 1e-4, "avoid": True}))     # nobody ever comes within 2e-4 m: no row binds
    for name in RESULT_ARRAYS:
        assert np.array_equal(getattr(base, name), getattr(off, name), equal_nan=True), name
        assert np.array_equal(getattr(base, name), getattr(tiny, name), equal_nan=True), name
    assert not tiny.avoided.any() and tiny.slack.max() == 0


def test_summary_reports_distances_even_without_a_section():
    sc, r = run(paper())
    s = summarize(r)["safety"]
    P = np.concatenate([r.poses[:, :, :2], r.leader[:, None, :2]], axis=1)
    d = np.linalg.norm(P[:, :, None] - P[:, None], axis=-1) + np.where(np.eye(6, dtype=bool), np.inf, 0)
    assert s["min_pair_distance"] == pytest.approx(d.min(), abs=1e-12)
    assert s["min_pair_distance"] == pytest.approx(0.0189, abs=5e-5)      # the issue: 0.019 m at t = 0.2 s
    assert s["radius"] is None and s["min_obstacle_clearance"] is None and s["collisions"] == 0
    assert s["avoidance"] is None


# ---------------------------------------------------------------- contacts measured

def brute_contacts(P, r, centers, radii):
    """O(n M^2) reference: distinct pairs ever in contact with their first sample; the same for obstacles."""
    pairs, hits = {}, {}
    n, M1, _ = P.shape
    for k in range(n):
        for i in range(M1):
            for j in range(i + 1, M1):
                if np.hypot(*(P[k, i] - P[k, j])) < 2 * r:
                    pairs.setdefault((i, j), k)
            for o in range(len(radii)):
                if np.hypot(*(P[k, i] - centers[o])) < radii[o] + r:
                    hits.setdefault((i, o), k)
    return pairs, hits


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_contacts_match_brute_force(seed):
    from core.safety import SafetySpec
    rng = np.random.default_rng(seed)
    n, M = 12, 9
    poses = np.concatenate([rng.uniform(0, 1.5, (n, M, 2)), np.zeros((n, M, 1))], axis=2)
    leader = np.concatenate([rng.uniform(0, 1.5, (n, 2)), np.zeros((n, 1))], axis=1)
    spec = SafetySpec(radius=0.08, centers=rng.uniform(0, 1.5, (3, 2)), radii=np.array([0.05, 0.1, 0.2]))
    c = contacts(np.arange(n) * 0.1, poses, leader, spec)
    P = np.concatenate([poses[:, :, :2], leader[:, None, :2]], axis=1)
    pairs, hits = brute_contacts(P, spec.radius, spec.centers, spec.radii)
    assert c.pairs == pairs and c.hits == hits and len(pairs) > 0 and len(hits) > 0
    D = np.linalg.norm(P[:, :, None] - P[:, None], axis=-1) + np.where(np.eye(M + 1, dtype=bool), np.inf, 0)
    assert np.allclose(c.pair_distance, D.min(axis=(1, 2)))
    gap = np.linalg.norm(P[:, :, None] - spec.centers[None, None], axis=-1) - spec.radii - spec.radius
    assert np.allclose(c.clearance, gap.min(axis=(1, 2)))
    s = c.summary(True)
    assert s["collisions"] == len(pairs) and s["obstacle_hits"] == len(hits)
    assert s["first_contact_t"] == pytest.approx(0.1 * min([*pairs.values(), *hits.values()]))


def test_head_on_closed_form():
    """Two robots 1 m apart driving at each other at 0.5 m/s each: the gap is 1 - t m, so with r = 0.095 the
    contact starts at the first sample after t = 0.81 s and the smallest distance is |1 - t| on the grid."""
    from core.safety import SafetySpec
    t = np.arange(0, 1.55, 0.1)
    x = 0.5 * t
    poses = np.stack([x, 0 * x, 0 * x], axis=1)[:, None, :]                  # R1 from 0 to the right
    leader = np.stack([1 - x, 0 * x, np.pi + 0 * x], axis=1)                 # the leader from 1 to the left
    c = contacts(t, poses, leader, SafetySpec(radius=0.095))
    assert c.pairs == {(0, 1): 9}
    assert c.first_contact[0] == pytest.approx(0.9) and c.first_contact[1] == "R1 and the leader touch"
    assert c.pair_distance == pytest.approx(np.abs(1 - t))


# ---------------------------------------------------------------- the filter

def captured_qps(d):
    """Every safety QP of a run (both phases), with the run solved by the GPNN: the numpy path, whose QPs
    can be seen (the compiled pass, core.safety_kernels.clusters, is the same to 1e-12: test_safety_compiled)."""
    got = []
    orig = SafetyFilter._solve
    compiled, safety_kernels.clusters = safety_kernels.clusters, None

    def spy(self, qp, info):
        x = orig(self, qp, info)
        got.append((qp, x))
        return x
    SafetyFilter._solve = spy
    try:
        simulate(scenario_from_dict(d))
    finally:
        SafetyFilter._solve = orig
        safety_kernels.clusters = compiled
    return got


@pytest.mark.parametrize("solve", ["each", "joint"])
@pytest.mark.parametrize("name", ["paper-bodies.json", "swap-four.json", "squeeze-two-obstacles.json"])
def test_gpnn_safety_qps_match_the_exact_solver(name, solve):
    d = json.loads((PRESETS / name).read_text())
    d["safety"]["solve"] = solve
    got = captured_qps(d)
    assert got, "the filter was never needed"
    slack = [qp for qp, _ in got if qp.H.shape[1] == 2]
    for qp, x in got:
        ex = solve_exact(qp)
        assert ex.ok.all()
        assert np.allclose(x, ex.x, atol=1e-7), (x, ex.x)
        assert kkt_residual(qp, ex.x, ex.y).max() < 1e-8
    if name == "paper-bodies.json" and solve == "each":
        assert slack, "the R1-obstacle squeeze needs slack in this case"


def test_filtered_step_keeps_the_next_sample_apart():
    """Random crowded starts: after any step whose safety QPs needed no slack, no two robots (and no robot
    and obstacle) are in contact at the next sample, whatever the MPC planned (the half-plane guarantee)."""
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(6):
        d = paper({"radius": 0.06, "avoid": True, "obstacles": [{"center": [3.3, 2.3], "radius": 0.05}]})
        for f in d["followers"]:
            f["pose"] = [float(3.5 + rng.uniform(-0.6, 0.6)), float(2.2 + rng.uniform(-0.6, 0.6)),
                         float(rng.uniform(-3, 3))]
        sc = scenario_from_dict(d)
        c0 = contacts(np.zeros(1), sc.poses[None], sc.leader_pose[None], sc.safety)
        if c0.pairs or c0.hits:
            continue
        sim = Simulation(sc)
        for _ in range(40):
            sim.step()
            c = contacts(np.zeros(1), sim.poses[None], sim.leader[None], sc.safety)
            if sim.filter_info.slack == 0:
                assert not c.pairs and not c.hits, (sim.k, c.pairs, c.hits)
                checked += 1
            if c.pairs or c.hits:
                break
    assert checked > 100


def test_filter_respects_speed_limits_and_leaves_omega():
    d = json.loads((PRESETS / "swap-four.json").read_text())
    d["limits"]["v_max"], d["limits"]["v_min"] = 0.8, -0.3
    sc, r = run(d)
    _, plain = run({**d, "safety": {**d["safety"], "avoid": False}})
    assert r.avoided.any()
    assert r.v.max() <= 0.8 + 1e-9 and r.v.min() >= -0.3 - 1e-9          # VIOLATION_TOL
    assert summarize(r)["violations_by_limit"]["v"] == 0
    k = int(np.flatnonzero(r.avoided.any(axis=1))[0])
    assert np.array_equal(r.omega[:k + 1], plain.omega[:k + 1])     # the turn rate of the plan is kept
    assert not np.array_equal(r.v[k], plain.v[k])


# ---------------------------------------------------------------- the presets, on trajectory.csv

def csv_positions(path: Path):
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    names = list(dict.fromkeys(r["robot"] for r in rows))
    P = np.array([[float(r["x"]), float(r["y"])] for r in rows]).reshape(-1, len(names), 2)
    return P


def run_cli(preset: Path, out: Path) -> dict:
    subprocess.run([sys.executable, "-m", "app.cli", "run", str(preset), "--out", str(out)], check=True,
                   cwd=ROOT, capture_output=True)
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("name", ["paper-bodies.json", "swap-four.json", "squeeze-two-obstacles.json"])
def test_avoiding_presets_never_touch_in_trajectory_csv_and_still_form(name, tmp_path):
    s = run_cli(PRESETS / name, tmp_path / "a")
    P = csv_positions(tmp_path / "a" / "trajectory.csv")
    spec = load_preset(PRESETS / name).safety
    D = np.linalg.norm(P[:, :, None] - P[:, None], axis=-1) + np.where(np.eye(P.shape[1], dtype=bool), np.inf, 0)
    assert D.min() >= 2 * spec.radius
    if len(spec.radii):
        gap = np.linalg.norm(P[:, :, None] - spec.centers[None, None], axis=-1) - spec.radii - spec.radius
        assert gap.min() >= 0
    assert s["safety"]["collisions"] == 0 and s["safety"]["obstacle_hits"] == 0
    assert s["safety"]["min_pair_distance"] == pytest.approx(D.min(), abs=1e-8)
    assert s["converged"] and s["final"]["shape_error"] < 3e-3 and s["violations"] == 0
    assert s["safety"]["avoidance"]["speed_changes"] > 0


@pytest.mark.parametrize("name", ["paper-bodies.json", "swap-four.json", "squeeze-two-obstacles.json"])
def test_without_avoidance_the_same_designs_touch(name):
    d = json.loads((PRESETS / name).read_text())
    d["safety"]["avoid"] = False
    s = summarize(simulate(scenario_from_dict(d)))["safety"]
    assert s["collisions"] + s["obstacle_hits"] >= 1 and s["first_contact_t"] is not None
    assert "touch" in s["text"] and s["min_pair_distance"] < 0.1 or s["obstacle_hits"]


def test_cli_names_the_first_contact(tmp_path):
    out = subprocess.run([sys.executable, "-m", "app.cli", "run", str(PRESETS / "paper-bodies-no-avoid.json"),
                          "--out", str(tmp_path / "o")], cwd=ROOT, capture_output=True, text=True, check=True)
    assert "CONTACT: R2 and the leader touch at 0.10 s" in out.stdout
    s = json.loads((tmp_path / "o" / "summary.json").read_text())["safety"]
    assert s["collisions"] == 1 and s["obstacle_hits"] == 1 and s["first_contact_t"] == pytest.approx(0.1)
    assert s["min_obstacle_clearance"] < 0


# ---------------------------------------------------------------- validation and the analysis

@pytest.mark.parametrize("safety, field", [
    ({"radius": -0.1}, "safety.radius"),
    ({"radius": 0}, "safety.radius"),
    ({"avoid": True}, "safety.radius"),
    ({"radius": 0.1, "avoid": "yes"}, "safety.avoid"),
    ({"radius": 0.1, "gamma": 1.5}, "safety.gamma"),
    ({"radius": 0.1, "obstacles": [{"center": [1, float("nan")], "radius": 0.1}]}, "safety.obstacles.0.center.1"),
    ({"radius": 0.1, "obstacles": [{"center": [1, 2], "radius": -1}]}, "safety.obstacles.0.radius"),
    ({"radius": 0.1, "obstacles": [{"center": [1, 2, 3], "radius": 1}]}, "safety.obstacles.0.center"),
    ({"radius": 0.1, "wall": 1}, "safety.wall"),
])
def test_bad_safety_sections_name_the_field(safety, field):
    with pytest.raises(PresetError) as e:
        parse_preset(paper(safety))
    assert any(line.startswith(field) for line in e.value.errors), e.value.errors


def test_cli_refuses_a_bad_section_and_writes_nothing(tmp_path):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(paper({"radius": -1})))
    p = subprocess.run([sys.executable, "-m", "app.cli", "run", str(f), "--out", str(tmp_path / "o")], cwd=ROOT,
                       capture_output=True, text=True)
    assert p.returncode == 2 and "safety.radius" in p.stderr and not (tmp_path / "o").exists()


def test_analysis_warns_of_close_slots_and_an_obstacle_on_the_leaders_path():
    sc = scenario_from_dict(paper({"radius": 0.13}))          # pentagon slots 0.25 m from the leader
    words = " ".join(analyze(sc).sentences(sc.scheme))
    assert "cannot be held" in words and "R4 and R5 start in contact" in words       # they start 0.224 m apart
    sc = scenario_from_dict(paper({"radius": 0.1}))
    assert analyze(sc).safety_warnings == []
    sc = scenario_from_dict(paper({"radius": 0.05, "obstacles": [{"center": [5.5, 4.2], "radius": 0.1}]}))
    words = " ".join(analyze(sc).sentences(sc.scheme))
    assert "leader's own path runs through obstacle 1" in words and "cannot be held" not in words
    sc = scenario_from_dict(paper({"radius": 0.05, "obstacles": [{"center": [3.5, 6.45], "radius": 0.08}]}))
    assert analyze(sc).safety_warnings == []      # R1's slot, not the leader's path
    assert analyze(scenario_from_dict(paper())).safety_warnings == []


def test_safety_section_round_trips_and_is_optional():
    p = parse_preset(paper({"radius": 0.05, "obstacles": [{"center": [1, 2], "radius": 0.3}]}))
    assert parse_preset(p.to_json()) == p
    assert "safety" not in parse_preset(paper()).to_json()


def test_filter_equals_the_closed_form_of_its_full_qp():
    """Robot i's hard QP min dv^2 over every separation row and the limits has the closed form 'the point of
    the feasible interval nearest 0'; the filter (which gives the GPNN only the tightest rows) must agree."""
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(25):
        d = paper({"radius": 0.07, "avoid": True, "solve": "each",
                   "obstacles": [{"center": [3.4, 2.3], "radius": 0.06}]})
        for f in d["followers"]:
            f["pose"] = [float(3.5 + rng.uniform(-0.5, 0.5)), float(2.2 + rng.uniform(-0.5, 0.5)),
                         float(rng.uniform(-3, 3))]
        sc = scenario_from_dict(d)
        filt = SafetyFilter(sc)
        v_hat = rng.uniform(-1.5, 1.5, sc.M)
        omega = rng.uniform(-1, 1, sc.M)
        robot, a, b = filt.rows(sc.poses, sc.leader_pose, v_hat, omega)
        v, info = filt.filter(sc.poses, sc.leader_pose, v_hat, omega)
        for i in range(sc.M):
            mine = robot == i
            lo = max(sc.v_min - v_hat[i], -sc.dv_max, -np.inf)
            hi = min(sc.v_max - v_hat[i], sc.dv_max)
            lo, hi = min(lo, 0.0), max(hi, 0.0)
            ai, bi = a[mine], b[mine]
            if not (bi > 0).any():
                assert v[i] == v_hat[i]                      # exactly the plan
                continue
            lo_f = max([lo, *(bi[ai > 0] / ai[ai > 0])])
            hi_f = min([hi, *(bi[ai < 0] / ai[ai < 0])])
            if lo_f > hi_f or ((ai == 0) & (bi > 0)).any():
                continue                                     # conflicting rows: the slack phase
            assert v[i] - v_hat[i] == pytest.approx(min(max(0.0, lo_f), hi_f), abs=1e-7)
            checked += 1
    assert checked >= 10


def test_avoidance_over_an_imperfect_network_sends_the_applied_speeds():
    """With a lossy network the safety filter still runs (the network path records z3 for it), and the
    period's messages carry the speeds the filter applied, not the NMPC's plan."""
    d = json.loads((PRESETS / "paper-lossy.json").read_text())
    d["safety"] = {"radius": 0.05, "avoid": True}
    d["duration"] = 2.0
    sim = Simulation(scenario_from_dict(d))
    checked = 0
    while not sim.done:
        sim.step()
        net = sim.controller.net
        assert net is not None
        slot = (net.k - 1) % (net.delay + 1)
        assert np.array_equal(net.rec_v[slot, :-1], sim.history("v")[-1])
        checked += int(sim.filter_info.changed is not None and sim.filter_info.changed.any())
    assert checked >= 1
    assert summarize(sim.result())["safety"]["collisions"] == 0
