"""SafetyFilter.qp (each robot's own safety QP, solve 'each') is the documented QP, read off its matrices:
min dv^2 (+ SLACK_WEIGHT s^2) s.t. a dv (+ T s) >= b per row, lo <= dv <= hi (and s >= 0), one QP per
robot, its rows packed first, padding rows all zero (mutation testing of core/safety.py, issue 21)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from core import scenario_from_dict
from core.safety import SLACK_WEIGHT, SafetyFilter

PRESETS = Path(__file__).resolve().parents[1] / "presets"


def filt():
    d = json.loads((PRESETS / "swap-four.json").read_text())
    d["safety"]["solve"] = "each"
    return SafetyFilter(scenario_from_dict(d))


@pytest.mark.parametrize("slack", [False, True])
def test_each_robots_qp_is_the_documented_one(slack):
    f = filt()
    T = f.sc.T
    slot = np.array([0, 0, 0, 2, 2])          # robot 1 has no row, robot 0 three, robot 2 two
    a = np.array([0.1, -0.05, 0.07, 0.2, -0.3])
    b = np.array([0.01, 0.02, -0.03, 0.04, 0.05])
    lo, hi = np.array([-1.0, -2.0, -0.5]), np.array([1.5, 0.5, 2.0])
    qp = f.qp(slot, a, b, lo, hi, slack=slack)
    nv = 2 if slack else 1
    K = 3                                     # the most rows of one robot
    assert qp.A.shape == (3, K + nv, nv) and qp.H.shape == (3, nv, nv) and qp.r.shape == (3, nv)
    rng = np.random.default_rng(0)
    for _ in range(5):                        # 1/2 x'Hx + r'x is dv^2 (+ w s^2)
        x = rng.normal(size=(3, nv))
        obj = 0.5 * np.einsum("bi,bij,bj->b", x, qp.H, x) + (qp.r * x).sum(axis=1)
        want = x[:, 0] ** 2 + (SLACK_WEIGHT * x[:, 1] ** 2 if slack else 0.0)
        assert np.allclose(obj, want, rtol=1e-14, atol=0)
    for robot, rows in ((0, [0, 1, 2]), (1, []), (2, [3, 4])):
        for p, k in enumerate(rows):          # the robot's rows first, in order
            coef = [a[k], T] if slack else [a[k]]
            assert np.array_equal(qp.A[robot, p], coef) and qp.l[robot, p] == b[k] and qp.h[robot, p] == np.inf
        for p in range(len(rows), K):         # padding: zero rows, unbounded
            assert not qp.A[robot, p].any() and qp.l[robot, p] == -np.inf and qp.h[robot, p] == np.inf
        bound = [1.0, 0.0] if slack else [1.0]
        assert np.array_equal(qp.A[robot, K], bound)
        assert qp.l[robot, K] == lo[robot] and qp.h[robot, K] == hi[robot]
        if slack:
            assert np.array_equal(qp.A[robot, K + 1], [0.0, 1.0])
            assert qp.l[robot, K + 1] == 0.0 and qp.h[robot, K + 1] == np.inf


def test_a_robot_past_the_rows_of_the_others_still_gets_its_qp():
    """Robots after the last one with a row still get their QP (only the bounds on dv)."""
    f = filt()
    qp = f.qp(np.array([0]), np.array([0.1]), np.array([0.01]), np.zeros(4) - 1, np.ones(4), slack=False)
    assert qp.A.shape == (4, 2, 1)
    assert np.array_equal(qp.l[:, 1], -np.ones(4)) and np.array_equal(qp.h[:, 1], np.ones(4))


def test_each_robots_rows_split_the_shortfall_as_documented():
    """rows(): two followers take half of their pair's shortfall each; a follower takes all of it against
    the leader and against an obstacle (the conditions of constraints(), whole)."""
    d = json.loads((PRESETS / "paper-bodies.json").read_text())
    d["safety"]["solve"] = "each"
    x, y, _ = d["followers"][0]["pose"]
    d["safety"]["obstacles"] = [{"center": [x + 0.15, y], "radius": 0.05}]     # within R1's reach
    sc = scenario_from_dict(d)
    f = SafetyFilter(sc)
    poses = sc.poses.copy()
    rng = np.random.default_rng(5)
    v, omega = rng.uniform(-1, 1, sc.M), rng.uniform(-1, 1, sc.M)
    i, j, ai, aj, short = f.constraints(poses, sc.leader_pose, v, omega)      # the reach rows() uses
    robot, a, b = f.rows(poses, sc.leader_pose, v, omega)
    pair, lead, obst = j >= 0, j == -1, j == -2
    assert pair.any() and lead.any() and obst.any()
    n1 = int((~obst).sum())
    want_robot = np.concatenate([i[~obst], j[pair], i[obst]])
    want_b = np.concatenate([np.where(pair[~obst], 0.5, 1.0) * short[~obst], 0.5 * short[pair], short[obst]])
    assert np.array_equal(robot, want_robot) and np.array_equal(b, want_b)
    assert np.array_equal(a[:n1], ai[~obst]) and np.array_equal(a[n1:n1 + pair.sum()], aj[pair])
