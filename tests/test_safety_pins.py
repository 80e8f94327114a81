"""Hand-computed cases that pin the safety filter's formulas (core.safety): the barrier rate gamma < 1, the
reach of the rows (gamma and the change bound dv_max in it), and the plan that stays allowed when it is
beyond the speed limits. Both filters: each robot alone and the joint QP."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from core import scenario_from_dict
from core.safety import SafetyFilter
from core.safety_joint import MARGIN

PAPER = json.loads((Path(__file__).resolve().parents[1] / "presets" / "paper-section-vi.json").read_text())
T = 0.1           # the paper's period
FAR = [[20.0, 20.0, 0.0], [30.0, 20.0, 0.0], [40.0, 20.0, 0.0], [50.0, 20.0, 0.0]]   # R2..R5, out of reach


def filt(r1, obstacles, gamma=1.0, solve="joint", radius=0.05, r2=None):
    """A filter for the paper's team with R1 at pose r1 (and R2 at r2), the others far away and static
    obstacles (center, radius)."""
    d = json.loads(json.dumps(PAPER))
    poses = [r1, *FAR] if r2 is None else [r1, r2, *FAR[1:]]
    for f, pose in zip(d["followers"], poses, strict=True):
        f["pose"] = pose
    d["safety"] = {"radius": radius, "gamma": gamma, "solve": solve,
                   "obstacles": [{"center": c, "radius": ro} for c, ro in obstacles]}
    sc = scenario_from_dict(d)
    assert sc.T == T and sc.dv_max == 2.0 and sc.v_max == 10.0 and sc.v_min == -10.0
    return SafetyFilter(sc), sc


@pytest.mark.parametrize("solve", ["each", "joint"])
@pytest.mark.parametrize("gamma, gap, v_expected", [
    # R1 drives at 2 m/s straight at an obstacle (radius 0.1; touch = 0.1 + 0.05 = 0.15 m), centres d m
    # apart, gap = d - 0.15. Next sample: d - 2 T = d - 0.2 ahead of the plan. The condition asks for
    # D = 0.15 + (1 - gamma) gap, so the speed is v = (d - D) / T = gamma gap / T, when that is below 2.
    (0.5, 0.35, 0.5 * 0.35 / T),       # 1.75 m/s
    (0.25, 0.35, 0.25 * 0.35 / T),     # 0.875 m/s: the row lies beyond 2 T vb gamma = 0.2 m, inside 2 T vb / gamma
    (0.5, 0.45, 2.0),                  # 0.5 * 0.45 / T = 2.25 >= the plan: the plan is kept exactly
])
def test_gamma_below_one_slows_the_approach_by_hand(solve, gamma, gap, v_expected):
    f, sc = filt([0.0, 0.0, 0.0], [([gap + 0.15, 0.0], 0.1)], gamma=gamma, solve=solve)
    v_hat = np.zeros(sc.M)
    v_hat[0] = 2.0
    v, _ = f.filter(sc.poses, sc.leader_pose, v_hat, np.zeros(sc.M), np.zeros(sc.M))
    if v_expected == 2.0:
        assert v[0] == 2.0
    else:
        # the joint QP asks MARGIN more; the each-robot QP exactly the condition
        assert v[0] == pytest.approx(v_expected - (MARGIN / T if solve == "joint" else 0.0), abs=1e-9)
    assert np.array_equal(v[1:], v_hat[1:])


@pytest.mark.parametrize("solve", ["each", "joint"])
@pytest.mark.parametrize("gamma, d, v_expected", [
    # R1 and R2 drive at each other at 2 m/s, centres d m apart (2 r = 0.1): next sample d - 0.4 ahead of the
    # plans. D = 0.1 + (1 - gamma)(d - 0.1); the shortfall D - (d - 0.4) is shared alike (by symmetry in the
    # joint QP, by the 50/50 split each alone): v = 2 - shortfall / (2 T).
    (0.5, 0.5, 2 - (0.3 - 0.1) / (2 * T)),            # 1.0 m/s each
    (0.25, 0.6, 2 - (0.1 + 0.75 * 0.5 - 0.2) / (2 * T)),   # 0.625 m/s each
])
def test_gamma_below_one_between_two_followers_by_hand(solve, gamma, d, v_expected):
    f, sc = filt([0.0, 0.0, 0.0], [], gamma=gamma, solve=solve, r2=[d, 0.0, np.pi])
    v_hat = np.zeros(sc.M)
    v_hat[:2] = 2.0
    v, _ = f.filter(sc.poses, sc.leader_pose, v_hat, np.zeros(sc.M), np.zeros(sc.M))
    margin = MARGIN / (2 * T) if solve == "joint" else 0.0
    assert v[:2] == pytest.approx([v_expected - margin] * 2, abs=1e-9)
    assert np.array_equal(v[2:], v_hat[2:])


@pytest.mark.parametrize("gamma", [1.0, 0.5])
def test_reach_covers_the_change_bound_and_grows_as_one_over_gamma(gamma):
    """Every plan 0 (the leader's 0.4 m/s is slower than dv_max): the fastest a robot can move this period is
    vb = 0 + dv_max = 2 m/s, so rows are posed for gaps below 2 T vb / gamma = 0.4 / gamma m, no further."""
    reach = 2 * T * 2.0 / gamma
    obstacles = [([0.15 + reach - 0.01, 0.0], 0.1), ([0.0, 0.15 + reach + 0.01], 0.1)]
    f, sc = filt([0.0, 0.0, 0.0], obstacles, gamma=gamma)
    i, j, ai, aj, short = f.constraints(sc.poses, sc.leader_pose, np.zeros(sc.M), np.zeros(sc.M))
    assert i.tolist() == [0] and j.tolist() == [-2]                 # the first obstacle only
    d = reach - 0.01 + 0.15                                         # its centre distance, straight ahead
    assert ai[0] == pytest.approx(-T) and aj[0] == 0
    assert short[0] == pytest.approx(0.15 + (1 - gamma) * (d - 0.15) - d)


@pytest.mark.parametrize("solve", ["each", "joint"])
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_a_plan_beyond_the_limits_stays_allowed(solve, sign):
    """R1's plan is 12 m/s beyond a limit (-12 below v_min = -10, or 12 above v_max: the NMPC's plan can be),
    driving onto an obstacle 1.3 m away (radius 0.1, touch 0.15): the next centre distance 1.3 - 1.2 = 0.1 is
    0.05 m short, so the filter takes 0.05 / T = 0.5 m/s off: |v| = 11.5 m/s. The plan's side of the bounds
    is never cut to the limit (that would force a change of 2)."""
    f, sc = filt([0.0, 0.0, 0.0], [([1.3 * sign, 0.0], 0.1)], solve=solve)
    v_hat = np.zeros(sc.M)
    v_hat[0] = 12.0 * sign
    v, _ = f.filter(sc.poses, sc.leader_pose, v_hat, np.zeros(sc.M), v_hat.copy())
    assert v[0] == pytest.approx(sign * (11.5 - (MARGIN / T if solve == "joint" else 0.0)), abs=1e-9)


def test_the_joint_change_bound_reaches_from_the_last_applied_speed():
    """R1 planned 3 m/s but was stopped last period (v_prev = 0). An obstacle of radius 1 (touch 1.05 m)
    has its centre 1.1 m ahead: the next distance 1.1 - v T must stay >= 1.05, so v <= 0.5 m/s. The joint
    QP may go as low as 0 - dv_max = -2 m/s (2 from the last speed): v = 0.5. The each-robot QP stays
    within dv_max of the plan (v >= 1): it needs slack, T s = 0.25 - 0.2 = 0.05 m (dv at its bound, since
    the unbounded optimum dv = -2.475 lies beyond it)."""
    obstacle = [([1.1, 0.0], 1.0)]
    f, sc = filt([0.0, 0.0, 0.0], obstacle)
    v_hat = np.zeros(sc.M)
    v_hat[0] = 3.0
    v, info = f.filter(sc.poses, sc.leader_pose, v_hat, np.zeros(sc.M), np.zeros(sc.M))
    assert v[0] == pytest.approx(0.5 - MARGIN / T, abs=1e-9) and info.slack == 0
    f, sc = filt([0.0, 0.0, 0.0], obstacle, solve="each")
    v, info = f.filter(sc.poses, sc.leader_pose, v_hat, np.zeros(sc.M))
    assert v[0] == pytest.approx(1.0, abs=1e-9) and info.slack == pytest.approx(0.05, abs=1e-9)


@pytest.mark.parametrize("plan, at_limit", [(10.0, True), (-10.0, True), (5.0, False)])
def test_a_plan_at_the_limits_is_named_when_its_cluster_needs_slack(plan, at_limit):
    """R1 is squeezed between a big disc ahead (radius 2: v <= 0.1 m/s keeps it off) and a small one it
    already overlaps behind (v >= 0.3 m/s takes it out): no speed meets both, the cluster needs slack.
    The finding 'the plan sat at the limits' is set exactly when R1's own plan was at v_max or v_min."""
    sign = 1.0 if plan > 0 else -1.0
    f, sc = filt([0.0, 0.0, 0.0],          # a negative plan drives it backwards: the discs swap sides
                 [([2.06 * sign, 0.0], 2.0), ([-0.12 * sign, 0.0], 0.1)])
    v_hat = np.zeros(sc.M)
    v_hat[0] = plan
    v, info = f.filter(sc.poses, sc.leader_pose, v_hat, np.zeros(sc.M), v_hat.copy())
    assert info.slack > 0 and info.slacked.tolist() == [True, False, False, False, False]
    assert info.plan_limited.tolist() == [at_limit, False, False, False, False]
