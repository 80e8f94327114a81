"""The joint filter's compiled pass (core.safety_kernels.clusters, pairs_within) gives today's numbers: the
numpy reference's (solve_clusters with the GPNN, near then within) to 1e-12, and DAQP's within the GPNN's
tolerance, per working set and over a seeded crowded run."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from core import kernels, load_preset, safety_kernels, simulate
from core.safety import SafetyFilter
from core.safety_joint import SLACK_PRICE, SLACK_WEIGHT, solve_clusters
from core.solvers import STEP, gpnn_factor, gpnn_solve, solve_exact

PRESETS = Path(__file__).resolve().parents[1] / "presets"
pytestmark = pytest.mark.skipif(safety_kernels.clusters is None, reason="numba not installed")
TOL, MAX_ITER = 1e-10, 200000


def gpnn(qp):
    f = gpnn_factor(qp.H, qp.A)
    return gpnn_solve(f, qp.r, qp.l, qp.h, None, TOL, MAX_ITER, iterate=kernels.gpnn_batch)[0]


def working_set(seed):
    """Random rows of a working set over M followers: pairs, rows against the leader (j = -1) and
    obstacles (j = -2), arcs of about T = 0.1 m per m/s, shortfalls up to 5 cm, bounds of +-2 m/s."""
    rng = np.random.default_rng(seed)
    M, n = 40, int(rng.integers(1, 30))
    i = rng.integers(0, M, n)
    j = np.where(rng.random(n) < 0.6, rng.integers(0, M, n), rng.choice([-1, -2], n))
    j = np.where(j == i, -1, j)
    ai = rng.uniform(-0.1, 0.1, n)
    aj = np.where(j >= 0, rng.uniform(-0.1, 0.1, n), 0.0)
    b = rng.uniform(0.0, 0.05, n)
    lo, hi = -rng.uniform(0, 2, M), rng.uniform(0, 2, M)
    return M, i, j, ai, aj, b, lo, hi


@pytest.mark.parametrize("seed", range(8))
def test_the_compiled_cluster_solve_is_solve_clusters(seed):
    M, i, j, ai, aj, b, lo, hi = working_set(seed)
    dv, s, lab, size, it, res = safety_kernels.clusters(M, i, j, ai, aj, b, lo, hi, SLACK_WEIGHT, SLACK_PRICE,
                                                        STEP, TOL, MAX_ITER)
    ref = solve_clusters(gpnn, M, i, j, ai, aj, b, lo, hi)
    assert np.array_equal(lab, ref[2]) and np.array_equal(size, ref[3])
    assert np.abs(dv - ref[0]).max() <= 1e-12 and np.abs(s - ref[1]).max() <= 1e-12
    assert it > 0 and res < 1e-6
    ex = solve_clusters(lambda qp: solve_exact(qp).x, M, i, j, ai, aj, b, lo, hi)
    assert np.abs(dv - ex[0]).max() <= 1e-7 and np.abs(s - ex[1]).max() <= 1e-7
    assert ((lo <= dv) & (dv <= hi)).all()
    # an infeasible row (no lever at all) needs its whole shortfall as slack, exactly as the reference
    ai2 = ai.copy()
    aj2 = aj.copy()
    ai2[0] = aj2[0] = 0.0
    got = safety_kernels.clusters(M, i, j, ai2, aj2, b, lo, hi, SLACK_WEIGHT, SLACK_PRICE, STEP, TOL, MAX_ITER)
    ref2 = solve_clusters(gpnn, M, i, j, ai2, aj2, b, lo, hi)
    assert abs(got[1][0] - b[0]) < 1e-6 and np.abs(got[1] - ref2[1]).max() <= 1e-12


def crowd(duration):
    return load_preset(PRESETS / "swarm-tree-100.json").with_preset_changes(
        duration=duration, safety={"radius": 0.1, "avoid": True})


def test_the_compiled_pair_check_is_near_then_within():
    sc = crowd(0.3)
    f = SafetyFilter(sc)
    rng = np.random.default_rng(2)
    for _ in range(3):
        v = rng.uniform(-3, 3, sc.M)
        omega = rng.uniform(-1, 1, sc.M)
        width = rng.uniform(0, 2, sc.M)
        lazy = f.near(sc.poses, sc.leader_pose, omega, 5.0, lazy=True).within(sc.poses, v, width)
        ref = f.near(sc.poses, sc.leader_pose, omega, 5.0).within(sc.poses, v, width)
        assert len(ref.i) > 10
        for name in ("i", "j", "D", "ii", "Do"):
            assert np.array_equal(getattr(lazy, name), getattr(ref, name)), name


def test_a_seeded_crowd_run_filters_todays_speeds(monkeypatch):
    """tree-100, r = 0.1 m, 3 s: the closed loop with the compiled pass against the numpy reference (1e-12
    m/s on every speed), and every period's filtered speeds against the exact solver's on the same input."""
    sc = crowd(3.0)
    seen = []
    orig = SafetyFilter.filter

    def spy(self, *a):
        v, info = orig(self, *a)
        seen.append((a, v))
        return v, info
    monkeypatch.setattr(SafetyFilter, "filter", spy)
    fast = simulate(sc)
    monkeypatch.setattr(SafetyFilter, "filter", orig)
    with monkeypatch.context() as m:
        m.setattr(safety_kernels, "clusters", None)
        m.setattr(safety_kernels, "pairs_within", None)
        ref = simulate(sc)
    assert fast.avoided.sum() > 50
    assert np.abs(fast.v - ref.v).max() <= 1e-12 and np.abs(fast.poses - ref.poses).max() <= 1e-12
    exact = SafetyFilter(sc.with_preset_changes(solver={"method": "exact"}))
    worst = max(float(np.abs(exact.filter(*a)[0] - v).max()) for a, v in seen)
    assert worst <= 1e-8
