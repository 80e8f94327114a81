"""The joint filter's shortcuts change no result: the compiled cluster bookkeeping (core.safety_kernels)
against its numpy reference, and the pre-check that drops rows (_Near.within) against the rows themselves
and against a run without it, bit for bit."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import core.safety_rows as safety_rows
from core import load_preset, safety_kernels, simulate
from core.safety import SafetyFilter
from core.safety_joint import MARGIN, _rank, cluster_labels

PRESETS = Path(__file__).resolve().parents[1] / "presets"
needs_numba = pytest.mark.skipif(safety_kernels.labels is None, reason="numba not installed")


@needs_numba
@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_labels_and_ranks_are_the_numpy_ones(seed):
    rng = np.random.default_rng(seed)
    M = int(rng.integers(1, 80))
    n = int(rng.integers(0, 120))
    i = rng.integers(0, M, n)
    j = np.where(rng.random(n) < 0.7, rng.integers(0, M, n), rng.choice([-1, -2], n))
    assert np.array_equal(safety_kernels.labels(M, i, j), cluster_labels(M, i, j))
    key = rng.integers(0, 9, n)
    assert np.array_equal(safety_kernels.rank(key), _rank(key))


def crowd(duration=1.5):
    return load_preset(PRESETS / "swarm-tree-100.json").with_preset_changes(
        duration=duration, safety={"radius": 0.1, "avoid": True})


def test_a_dropped_row_holds_at_every_speed_within_the_bounds(monkeypatch):
    """On the 100-follower crowd's first periods: for random speeds v_hat + d, |d| <= width, every row the
    pre-check dropped, linearised there (the rows of all pairs, not pruned), holds with room: its shortfall
    plus the margin stays below -|a_i d_i + a_j d_j|, so it can neither start the working set nor break."""
    sc = crowd()
    seen = []
    orig = SafetyFilter.filter

    def spy(self, poses, leader, v_hat, omega, v_prev=None):
        seen.append((poses.copy(), leader.copy(), v_hat.copy(), omega.copy()))
        return orig(self, poses, leader, v_hat, omega, v_prev)
    monkeypatch.setattr(SafetyFilter, "filter", spy)
    simulate(sc)
    f = SafetyFilter(sc)
    rng = np.random.default_rng(1)
    dropped_total = 0
    for poses, leader, v_hat, omega in seen[::3]:
        near = f.near(poses, leader, omega, 12.0)
        width = np.full(sc.M, sc.dv_max)
        kept = near.within(poses, v_hat, width)
        pairs = {(a, b) for a, b in zip(kept.i, kept.j, strict=True)}
        drop = np.array([(a, b) not in pairs for a, b in zip(near.i, near.j, strict=True)])
        dropped_total += int(drop.sum())
        for _ in range(5):
            d = rng.uniform(-1, 1, sc.M) * width
            i, j, ai, aj, b = near.rows_at(poses, v_hat + d)
            i, j, ai, aj, b = i[:len(drop)][drop], j[:len(drop)][drop], ai[:len(drop)][drop], \
                aj[:len(drop)][drop], b[:len(drop)][drop]
            b = b + ai * d[i] + np.where(j >= 0, aj * d[np.maximum(j, 0)], 0.0)      # in dv from the plan
            lhs = np.abs(ai * d[i]) + np.abs(np.where(j >= 0, aj * d[np.maximum(j, 0)], 0.0))
            assert (b + MARGIN + lhs < 0).all()
    assert dropped_total > len(seen[::3]) * 1000        # it drops most of the ~4000 candidate pairs


def test_the_run_is_the_run_without_the_precheck(monkeypatch):
    sc = crowd(2.0)
    fast = simulate(sc)
    monkeypatch.setattr(safety_rows._Near, "within", lambda self, poses, v_hat, width: self)
    monkeypatch.setattr(safety_kernels, "pairs_within", None)      # near's bounds D in numpy, not deferred
    full = simulate(sc)
    assert fast.avoided.any()
    for name in ("poses", "v", "omega", "avoided", "slack"):
        assert np.array_equal(getattr(fast, name), getattr(full, name)), name


@needs_numba
def test_the_compiled_rows_are_the_numpy_rows(monkeypatch):
    """_Near.rows_at compiled and in numpy, bit for bit, on the crowd and on paper-bodies (an obstacle),
    with a degenerate row (two robots predicted at the same point: the fallback normal)."""
    for sc in (crowd(), load_preset(PRESETS / "paper-bodies.json")):
        f = SafetyFilter(sc)
        rng = np.random.default_rng(3)
        poses = sc.poses.copy()
        poses[1, :2] = poses[0, :2]
        for _ in range(3):
            v = rng.uniform(-2, 2, sc.M)
            v[:2] = 0.0
            omega = rng.uniform(-1, 1, sc.M)
            near = f.near(poses, sc.leader_pose, omega, 100.0)      # a reach of 20 m: every obstacle
            assert len(near.i) and (sc.M > 5 or len(near.ii))
            fast = near.rows_at(poses, v)
            with monkeypatch.context() as m:
                m.setattr(safety_kernels, "rows", None)
                ref = near.rows_at(poses, v)
            for a, b in zip(fast, ref, strict=True):
                assert a.dtype == b.dtype and np.array_equal(a, b)
                assert np.array_equal(np.signbit(a), np.signbit(b))
