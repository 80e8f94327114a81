"""Pins against the survivors of a seeded random sample of the safety modules' mutants (issue 21, item 5;
docs/SAFETY.md, "Mutation testing of the filter"): each test names what it holds, on hand-made cases."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from core import scenario_from_dict
from core.safety import Contacts, SafetyFilter, contacts
from core.safety_report import start_block, start_text

PRESETS = Path(__file__).resolve().parents[1] / "presets"


def _contacts(pairs=None, hits=None, n=4, M=2, d=0.5) -> Contacts:
    return Contacts(t=np.arange(n) * 0.1, radius=0.05, pair_distance=np.full(n, d), clearance=np.full(n, 0.2),
                    pairs=pairs or {}, hits=hits or {}, M=M)


def test_new_contacts_are_counted_once_each():
    c = _contacts(pairs={(0, 1): 2, (0, 2): 0}, hits={(1, 0): 3, (0, 0): 0})
    b = start_block(c, np.zeros((3, 2)) + np.arange(3)[:, None], None)
    assert b == {"start_contacts": [], "new_collisions": 1, "new_obstacle_hits": 1}


def test_one_pair_is_a_pair_and_two_are_pairs():
    one = _contacts(pairs={(0, 1): 2}).text()
    assert "1 robot pair and 0 robot-obstacle pairs in contact" in one
    two = _contacts(pairs={(0, 1): 2, (1, 2): 3}, hits={(0, 0): 1}).text()
    assert "2 robot pairs and 1 robot-obstacle pair in contact" in two


def test_a_start_overlap_in_a_one_sample_record_is_told():
    """A record of the start alone (no period run yet): the start's overlap is told, no closest approach
    after the start exists."""
    c = _contacts(pairs={(0, 2): 0}, n=1, d=0.07)
    block = {"start_contacts": [{"robots": ["R1", "the leader"], "fix": "move R1's start at least 0.030 m away "
                                 "from the leader"}]}
    text = start_text(c, block)
    assert text.startswith("no contact begins during the run (radius 0.05 m; one robot)")
    assert text.endswith("in contact at the start: R1 and the leader (move R1's start at least 0.030 m away "
                         "from the leader)")


@pytest.mark.parametrize("method", ["gpnn", "exact"])
def test_the_compiled_cluster_solve_is_the_gpnn_s_only(method):
    """The compiled cluster pass runs the GPNN: with the solver method 'exact' the filter takes the numpy
    path and DAQP (no GPNN iterations counted), with 'gpnn' the compiled one (when numba is there)."""
    from core import safety_kernels
    from core.safety import FilterInfo
    d = json.loads((PRESETS / "swap-four.json").read_text())
    d["solver"]["method"] = method
    f = SafetyFilter(scenario_from_dict(d))
    got = f._compiled(FilterInfo())
    if method == "exact" or safety_kernels.clusters is None:
        assert got is None
    else:
        assert callable(got)


def test_contacts_times_are_seconds_as_floats():
    P = np.zeros((3, 2, 3))
    P[:, 1, 0] = [1.0, 0.05, 1.0]
    c = contacts(np.array([0, 1, 2]), P[:, :1], P[:, 1], None)
    assert c.t.dtype == float and c.pair_distance.tolist() == [1.0, 0.05, 1.0]


def test_an_obstacle_row_that_can_bind_is_never_dropped_by_the_precheck():
    """_Near.within on obstacles: one follower placed at random around paper-bodies' obstacle and headed
    about at it (the others far away), planned speed v_hat and change bound w = dv_max. Every obstacle row
    that asks for a change at some speed v_hat + d, |d| <= w (a grid of d), is kept; rows on every side of
    the obstacle, x and y."""
    from core import load_preset
    sc = load_preset(PRESETS / "paper-bodies.json")
    f = SafetyFilter(sc)
    c = sc.safety.centers[0]
    rng = np.random.default_rng(3)
    w = np.full(sc.M, sc.dv_max)
    grid = np.linspace(-1.0, 1.0, 41)
    binding = kept_any = 0
    for _ in range(300):
        poses = np.column_stack([np.arange(sc.M) * 50.0 + 100.0, np.zeros(sc.M), np.zeros(sc.M)])
        ang, dist = rng.uniform(0, 2 * np.pi), rng.uniform(0.14, 0.45)
        heading = ang + np.pi + rng.uniform(-0.3, 0.3)       # about towards the obstacle
        poses[0] = [c[0] + dist * np.cos(ang), c[1] + dist * np.sin(ang), heading]
        omega = np.zeros(sc.M)
        v_hat = np.zeros(sc.M)
        v_hat[0] = rng.uniform(-0.3, 0.3)
        leader = np.array([-100.0, -100.0, 0.0])
        near = f.near(poses, leader, omega, 12.0)
        kept = near.within(poses, v_hat, w)
        asks = False
        for d0 in grid * w[0]:
            d = np.zeros(sc.M)
            d[0] = d0
            _, j, _, _, b = near.rows_at(poses, v_hat + d)
            asks |= bool((b[j == -2] + 1e-6 > 0).any())
        binding += asks
        kept_any += bool(len(kept.ii))
        if asks:
            assert list(kept.ii) == [0]
    assert binding >= 30 and kept_any >= binding      # many cases where the row binds, all of them kept


def test_the_plan_at_limits_finding_names_its_robots_and_periods():
    from types import SimpleNamespace

    from core.safety_report import plan_text, slack_block
    slacked = np.array([[False, False, False], [True, True, False], [False, True, True]])
    limited = np.array([[False, False, False], [False, True, False], [False, False, False]])
    res = SimpleNamespace(slacked=slacked, plan_limited=limited, scenario=SimpleNamespace(M=3),
                          t=np.array([0.0, 0.1, 0.2, 0.3]))
    a = slack_block(res)
    assert a == {"slack_robots": ["R1", "R2", "R3"],
                 "slack_clusters": [{"t": 0.1, "robots": ["R1", "R2"]}, {"t": 0.2, "robots": ["R2", "R3"]}],
                 "plan_at_limits": [{"t": 0.1, "robots": ["R2"]}], "plan_at_limits_steps": 1}
    two = {"plan_at_limits": [{"t": 0.8, "robots": ["R8", "R9"]}], "plan_at_limits_steps": 2}
    assert plan_text(two) == ("; the NMPC's own plan sat at the speed limits in 2 of the steps that needed slack "
                              "(first R8, R9 at 0.80 s): there the plan, not the filter, left no way apart")
    many = {"plan_at_limits": [{"t": 0.8, "robots": [f"R{k}" for k in range(1, 9)]}], "plan_at_limits_steps": 1}
    assert "(first R1, R2, R3, R4, R5, R6 ... at 0.80 s)" in plan_text(many)
    six = {"plan_at_limits": [{"t": 0.8, "robots": [f"R{k}" for k in range(1, 7)]}], "plan_at_limits_steps": 1}
    assert "(first R1, R2, R3, R4, R5, R6 at 0.80 s)" in plan_text(six)
    assert plan_text({"plan_at_limits": []}) == ""


@pytest.mark.parametrize("l, h", [(1.0, 2.0), (-3.0, -2.0)])
def test_the_compiled_cluster_qp_reports_a_bound_violation_in_its_residual(l, h):
    """_diag_qp's KKT residual (the filter's reported residual) counts both bounds, as core.qp.kkt_residual
    does: min x^2 s.t. l <= x <= h stopped before its first step (x = 0, y = 0) violates one bound by
    its distance; run to the end it meets the bound."""
    from core import safety_kernels
    from core.qp import QP, kkt_residual
    from core.solvers import STEP
    args = (np.array([2.0]), np.array([0.0]), np.array([[1.0]]), np.array([l]), np.array([h]), STEP, 1e-12)
    x, it, res = safety_kernels._diag_qp(*args, 0)
    qp = QP(np.array([[[2.0]]]), np.zeros((1, 1)), np.ones((1, 1, 1)), np.array([[l]]), np.array([[h]]))
    assert x[0] == 0.0 and res == kkt_residual(qp, x[None], np.zeros((1, 1)))[0] == min(abs(l), abs(h))
    x, it, res = safety_kernels._diag_qp(*args, 100000)
    assert x[0] == pytest.approx(l if l > 0 else h, abs=1e-9) and res < 1e-9 and it > 0


def test_one_pair_of_close_slots_is_a_pair():
    from core.safety_report import design_warnings
    d = json.loads((PRESETS / "paper-bodies.json").read_text())
    d["followers"][1]["offset"] = [d["followers"][0]["offset"][0] + 0.05, d["followers"][0]["offset"][1]]
    (w, *_) = design_warnings(scenario_from_dict(d))
    assert "R1 and R2 are 0.050 m apart" in w and "(1 pair of slots too close)" in w


def test_a_row_without_lever_goes_to_the_slack_phase():
    """solve 'each': a follower already inside an obstacle's reach (0.1 m from its centre, touching needs
    0.13 m) and headed square to it with a plan of 0 m/s: its row's lever n.g is exactly 0, no speed meets
    it, so the robot keeps its plan and the whole shortfall, 0.03 m, is slack."""
    from core import load_preset
    sc = load_preset(PRESETS / "paper-bodies.json").with_preset_changes(
        safety={"radius": 0.05, "avoid": True, "solve": "each",
                "obstacles": [{"center": [0.0, 0.0], "radius": 0.08}, {"center": [10.0, 0.0], "radius": 0.08}]})
    poses = np.column_stack([np.arange(sc.M) * 50.0 + 100.0, np.zeros(sc.M), np.zeros(sc.M)])
    poses[0] = [0.0, -0.1, 0.0]
    # beside it R2 drives at the second obstacle: 0.3 m away, a plan of 2 m/s would end 0.1 m from its
    # centre; its row (lever -T) holds it to 1.7 m/s, which ends 0.13 m away, just touching
    poses[1] = [9.7, 0.0, 0.0]
    v_hat = np.zeros(sc.M)
    v_hat[1] = 2.0
    v, info = SafetyFilter(sc).filter(poses, np.array([-100.0, -100.0, 0.0]), v_hat, np.zeros(sc.M))
    assert v[0] == 0.0 and info.slack == pytest.approx(0.03, abs=1e-9)
    assert v[1] == pytest.approx(1.7, abs=1e-6)


def test_a_record_without_slack_flags_has_an_empty_slack_block():
    from types import SimpleNamespace

    from core.safety_report import slack_block
    empty = {"slack_robots": [], "slack_clusters": [], "plan_at_limits": [], "plan_at_limits_steps": 0}
    assert slack_block(SimpleNamespace(slacked=None)) == empty
    assert slack_block(SimpleNamespace(slacked=np.zeros((0, 3), bool))) == empty
