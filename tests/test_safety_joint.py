"""The joint safety QP (core.safety_joint): clusters, the working set and the exact penalty against hand
results and DAQP on the full QP of every follower, infeasible clusters named, the limits kept, and the
100-follower crowd counted on trajectory.csv."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from csv_util import csv_contacts, csv_speeds

import core.safety as safety
from core import load_preset, scenario_from_dict, simulate
from core.metrics import summarize
from core.qp import QP
from core.safety import SafetyFilter
from core.safety_joint import MARGIN, cluster_labels, joint_dv
from core.solvers import solve_exact

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "presets"
PAPER = json.loads((PRESETS / "paper-section-vi.json").read_text())


def exact(qp):
    return solve_exact(qp).x


def test_clusters_are_the_connected_components_of_the_follower_pairs():
    i = np.array([0, 1, 3, 5, 2])
    j = np.array([1, 2, -1, 6, -2])        # R4 against the leader, R3 against an obstacle: no second follower
    assert cluster_labels(8, i, j).tolist() == [0, 0, 0, 1, -1, 2, 2, -1]


def test_a_broken_row_joins_the_working_set_and_the_optimum_is_by_hand():
    """R1 must gain 1 m/s (row dv1 >= 1 against the leader); its row with R2 (-dv1 + dv2 >= -0.5) holds at
    the plan, breaks once R1 speeds up, joins, and R2 gives way: min dv1^2 + dv2^2 is then (1, 0.5), each
    row plus the margin."""
    i, j = np.array([0, 0]), np.array([-1, 1])
    ai, aj, b = np.array([1.0, -1.0]), np.array([0.0, 1.0]), np.array([1.0, -0.5])
    out = joint_dv(exact, 2, i, j, ai, aj, b, np.full(2, -2.0), np.full(2, 2.0))
    assert out.rounds == 2 and out.clusters == 1 and out.largest == 2
    assert out.dv == pytest.approx([1 + MARGIN, 0.5 + 2 * MARGIN], abs=1e-9)
    assert out.slack == 0 and not out.slacked.any()


@pytest.mark.parametrize("solver", ["gpnn", "exact"])
def test_an_infeasible_cluster_uses_the_least_slack_and_names_its_robots(solver):
    """R1 needs dv >= 3 but may change by 2: the limit holds (dv = 2) and the slack is the rest, s = 1 m
    (the slack price rho = 1e3 per m beats the 2 dv / a = 4 of a larger change). R3 alone is feasible."""
    filt = SafetyFilter(scenario_from_dict({**PAPER, "safety": {"radius": 0.05},
                                            "solver": {**PAPER["solver"], "method": solver}}))
    info = safety.FilterInfo()
    i, j = np.array([0, 2]), np.array([-1, -2])
    ai, aj, b = np.array([1.0, -1.0]), np.zeros(2), np.array([3.0 - MARGIN, 0.5 - MARGIN])
    out = joint_dv(lambda qp: filt._solve(qp, info), 5, i, j, ai, aj, b, np.full(5, -2.0), np.full(5, 2.0))
    assert out.dv == pytest.approx([2.0, 0, -0.5, 0, 0], abs=1e-7)
    assert out.slack == pytest.approx(1.0, abs=1e-7)
    assert out.slacked.tolist() == [True, False, False, False, False]


def test_two_rows_that_pull_apart_share_the_slack_by_symmetry():
    """dv >= 1 and dv <= -1 on one robot: by symmetry dv = 0 and each row takes s = 1 m."""
    out = joint_dv(exact, 1, np.array([0, 0]), np.array([-1, -1]), np.array([1.0, -1.0]), np.zeros(2),
                   np.array([1.0, 1.0]) - MARGIN, np.array([-2.0]), np.array([2.0]))
    assert out.dv == pytest.approx([0.0], abs=1e-9) and out.slack == pytest.approx(1.0, abs=1e-9)


def full_qp(a_rows, b, lo, hi) -> QP:
    """The hard QP of every follower at once, min |dv|^2 s.t. a_rows dv >= b, lo <= dv <= hi, one batch."""
    m, M = a_rows.shape
    A = np.vstack([a_rows, np.eye(M)])[None]
    l = np.r_[b, lo][None]
    h = np.r_[np.full(m, np.inf), hi][None]
    return QP(2.0 * np.eye(M)[None], np.zeros((1, M)), A, l, h)


def test_one_pass_equals_daqp_on_the_full_qp_of_every_follower(monkeypatch):
    """Clusters and the working set are exact: with one linearisation the filter's dv is the optimum of
    one QP over every follower and every row (DAQP), on random crowded starts with an obstacle."""
    monkeypatch.setattr(safety, "LINEARISATIONS", 1)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(30):
        d = {**json.loads(json.dumps(PAPER)), "safety": {"radius": 0.08, "obstacles": [
            {"center": [3.4, 2.3], "radius": 0.06}]}}
        for f in d["followers"]:
            f["pose"] = [float(3.5 + rng.uniform(-0.45, 0.45)), float(2.2 + rng.uniform(-0.45, 0.45)),
                         float(rng.uniform(-3, 3))]
        sc = scenario_from_dict(d)
        filt = SafetyFilter(sc)
        v_hat, omega = rng.uniform(-1.5, 1.5, sc.M), rng.uniform(-1, 1, sc.M)
        v_prev = rng.uniform(-1.5, 1.5, sc.M)
        v, info = filt.filter(sc.poses, sc.leader_pose, v_hat, omega, v_prev)
        i, j, ai, aj, b = filt.constraints(sc.poses, sc.leader_pose, v_hat, omega)
        if not (b > 0).any():
            assert np.array_equal(v, v_hat)
            continue
        if info.slack > 0:
            continue
        rows = np.zeros((len(i), sc.M))
        rows[np.arange(len(i)), i] = ai
        two = j >= 0
        rows[np.flatnonzero(two), j[two]] += aj[two]
        lo = np.minimum(np.maximum(sc.v_min, np.minimum(v_hat, v_prev) - sc.dv_max) - v_hat, 0.0)
        hi = np.maximum(np.minimum(sc.v_max, np.maximum(v_hat, v_prev) + sc.dv_max) - v_hat, 0.0)
        ref = solve_exact(full_qp(rows, b + MARGIN, lo, hi))
        assert ref.ok.all()
        assert v - v_hat == pytest.approx(ref.x[0], abs=1e-7)
        checked += 1
    assert checked >= 8


def test_the_joint_filter_keeps_the_next_sample_apart_and_the_limits(monkeypatch):
    """Random crowded starts (no overlap at t = 0), the whole closed loop: after a step without slack no two
    robots touch at the next sample; every speed the filter changes stays within +-v_max and within dv_max
    of the plan or of the last applied speed (or between them)."""
    from core import Simulation
    from core.safety import contacts
    seen = spy_filter(monkeypatch)
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(5):
        d = {**json.loads(json.dumps(PAPER)), "safety": {"radius": 0.06, "obstacles": [
            {"center": [3.3, 2.3], "radius": 0.05}]}}
        for f in d["followers"]:
            f["pose"] = [float(3.5 + rng.uniform(-0.6, 0.6)), float(2.2 + rng.uniform(-0.6, 0.6)),
                         float(rng.uniform(-3, 3))]
        sc = scenario_from_dict(d)
        if contacts(np.zeros(1), sc.poses[None], sc.leader_pose[None], sc.safety).pairs:
            continue
        sim = Simulation(sc)
        for _ in range(40):
            sim.step()
            c = contacts(np.zeros(1), sim.poses[None], sim.leader[None], sc.safety)
            if sim.filter_info.slack == 0:
                assert not c.pairs and not c.hits, (sim.k, c.pairs, c.hits)
                checked += 1
    assert checked > 100
    assert within_limits(seen, sc) >= 1


def spy_filter(monkeypatch) -> list:
    """Record (v_hat, v_prev, v) of every filtered period."""
    seen = []
    orig = SafetyFilter.filter

    def spy(self, poses, leader, v_hat, omega, v_prev=None):
        v, info = orig(self, poses, leader, v_hat, omega, v_prev)
        seen.append((v_hat.copy(), v_prev.copy(), v.copy()))
        return v, info
    monkeypatch.setattr(SafetyFilter, "filter", spy)
    return seen


def within_limits(seen, sc) -> int:
    """Every speed the filter changed is within +-v_max and within dv_max of the plan or the last applied
    speed (or between them); returns how many it changed."""
    changed = 0
    for v_hat, v_prev, v in seen:
        ch = v != v_hat
        changed += int(ch.sum())
        assert (np.abs(v[ch]) <= sc.v_max + 1e-12).all()
        assert (v[ch] >= np.minimum(v_hat, v_prev)[ch] - sc.dv_max - 1e-12).all()
        assert (v[ch] <= np.maximum(v_hat, v_prev)[ch] + sc.dv_max + 1e-12).all()
    return changed


def test_the_exact_solver_gives_the_same_run():
    """The check: the solver method 'exact' (DAQP) solves the same cluster QPs; the runs agree."""
    d = json.loads((PRESETS / "swap-four.json").read_text())
    d["duration"] = 3.0
    g = simulate(scenario_from_dict(d))
    d["solver"]["method"] = "exact"
    e = simulate(scenario_from_dict(d))
    assert g.avoided.any() and np.array_equal(g.avoided, e.avoided)
    assert np.abs(g.poses - e.poses).max() < 1e-6


# ---------------------------------------------------------------- the crowd, on trajectory.csv



def test_tree_100_no_contact_begins_after_the_start_and_it_settles_in_time(monkeypatch):
    from app.outputs.files import trajectory_csv
    base = load_preset(PRESETS / "swarm-tree-100.json")
    seen = spy_filter(monkeypatch)
    on = simulate(base.with_preset_changes(safety={"radius": 0.1, "avoid": True}))
    assert within_limits(seen, base) > 50
    text = trajectory_csv(on)
    found = csv_contacts(text, 0.1)
    assert (np.abs(csv_speeds(text)) <= base.v_max + 1e-9).all()     # the rows the user gets keep the limits
    assert found and set(found.values()) == {0}, found            # every contact is there at t = 0
    assert ("L", "R45") in found
    s = summarize(on)
    assert [c["robots"] for c in s["safety"]["start_contacts"]] == [["R45", "the leader"]]
    assert s["safety"]["new_collisions"] == 0 and s["violations"] == 0
    assert np.abs(on.v).max() <= base.v_max
    off = summarize(simulate(base.with_preset_changes(safety={"radius": 0.1, "avoid": False})))
    assert off["safety"]["new_collisions"] > 10
    assert s["settling_time"]["1e-2"] <= off["settling_time"]["1e-2"] + 2.0


@pytest.mark.parametrize("seed", range(4))
def test_clusters_match_scipys_connected_components(seed):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    rng = np.random.default_rng(seed)
    M = 60
    i = rng.integers(0, M, 70)
    j = np.where(rng.random(70) < 0.8, rng.integers(0, M, 70), -1)
    lab = cluster_labels(M, i, j)
    pair = j >= 0
    _, ref = connected_components(coo_matrix((np.ones(pair.sum()), (i[pair], j[pair])), shape=(M, M)),
                                  directed=False)
    used = np.zeros(M, bool)
    used[i] = True
    used[j[pair]] = True
    assert (lab[~used] == -1).all()
    a, b = np.meshgrid(np.flatnonzero(used), np.flatnonzero(used))
    assert np.array_equal(lab[a] == lab[b], ref[a] == ref[b])          # the same partition
    assert sorted(set(lab[used])) == list(range(len(set(ref[used]))))


def test_the_compiled_network_is_gpnn_iterate():
    """kernels.gpnn_batch runs the same Euler steps as solvers.gpnn_iterate (the numpy reference)."""
    from core import kernels
    from core.solvers import gpnn_factor, gpnn_iterate
    if not kernels.HAVE_NUMBA:
        pytest.skip("numba not installed")
    rng = np.random.default_rng(3)
    B, n, m = 6, 4, 3
    H = np.stack([np.diag(rng.uniform(1, 3, n)) for _ in range(B)])
    A = rng.normal(size=(B, m, n))
    f = gpnn_factor(H, A)
    rho = rng.normal(size=(B, m))
    ax = (f.As @ rng.normal(size=(B, n, 1)))[:, :, 0]        # a feasible point: the QPs have solutions
    lo = ax - rng.uniform(0, 1, (B, m))
    hi = ax + rng.uniform(0, 1, (B, m))
    y0 = np.zeros((B, m))
    for cap in (5, 100000):
        ya, ita, ra = gpnn_iterate(f.phi, f.step, rho, lo, hi, y0, 1e-10, cap)
        yb, itb, rb = kernels.gpnn_batch(f.phi, f.step, rho, lo, hi, y0, 1e-10, cap)
        assert np.array_equal(ita, itb) and np.allclose(ya, yb, atol=1e-9) and np.allclose(ra, rb, atol=1e-11)
        assert (ita == cap).all() if cap == 5 else (ra <= 1e-10).all()
