"""Checks that fail when the error-prone formulas break (issue #12): the u2 bounds of NOTES item 6 on
both sides, a closed loop where the speed bound binds, a GPNN run that never calls the exact solver,
the analysis' spectral radius against finite differences of the implemented controller, a closed loop
turning the other way, the metrics on hand-built series, the figures' content, and the policy for QPs
that cannot be solved as posed (with its accounting and the iteration budget)."""
from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import core
from core import metrics
from core.analysis import analyze
from core.controller import Controller
from core.subqp import StepInfo
from core.model import v_from_u2
from core.qp import relax_chain


def _mid(sc, steps):
    sim = core.Simulation(sc)
    for _ in range(steps):
        sim.step()
    return sim


# ---------------------------------------------------------------- NOTES item 6: the u2 bounds, exactly

@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_u2_bounds_map_the_speed_limits_exactly(paper, backend):
    """u2 in [v_min - (1 + alpha^2) omega_i xi2_i, v_max - (1 + alpha^2) omega_i xi2_i] (NOTES item 6) with
    the planned omega and the predicted z3 (du = 0), both bounds, every step of the control horizon."""
    sc = paper.with_preset_changes(coordination={"scheme": "hold"}, limits={"v_max": 3.0, "v_min": -1.5})
    sim = _mid(sc, 9)
    ctrl = Controller(sc, backend=backend)
    ctrl.omega_prev, ctrl.u2_prev, ctrl.v_prev = (x.copy() for x in (sim.controller.omega_prev,
                                                                     sim.controller.u2_prev, sim.controller.v_prev))
    z, zL, e1, e2 = ctrl.measure(sim.poses, sim.leader)
    rng = np.random.default_rng(7)
    plan = rng.normal(0.2, 0.3, (sc.M, sc.N))         # a planned omega that changes along the horizon
    info = StepInfo()
    sub, *_ = ctrl.lateral_problem(z, zL, e2, plan, plan[:, 0], info)
    _, _, z3 = ctrl.lateral_model(z, plan)
    assert info.relaxed == [0, 0]
    k2 = 1.0 + sc.alpha ** 2
    Nu = sc.Nu
    lo = sub.l0[:, :Nu] + ctrl.u2_prev[:, None]
    hi = sub.h0[:, :Nu] + ctrl.u2_prev[:, None]
    np.testing.assert_allclose(lo, sc.v_min - k2 * plan[:, :Nu] * z3[:, :Nu], rtol=0, atol=1e-12)
    np.testing.assert_allclose(hi, sc.v_max - k2 * plan[:, :Nu] * z3[:, :Nu], rtol=0, atol=1e-12)
    # and the other side of the map: v from u2 (12) turns these bounds back into v_min, v_max
    np.testing.assert_allclose(v_from_u2(lo[:, 0], plan[:, 0], z[:, 2], sc.alpha), sc.v_min, atol=1e-12)
    np.testing.assert_allclose(v_from_u2(hi[:, 0], plan[:, 0], z[:, 2], sc.alpha), sc.v_max, atol=1e-12)
    # increments and heading rows: [-dv_max, dv_max], [-domega_max, domega_max], omega in +-omega_max
    assert np.all(sub.l0[:, -Nu:] == -sc.dv_max) and np.all(sub.h0[:, -Nu:] == sc.dv_max)
    sub1, _ = ctrl.heading_problem(e1, StepInfo())
    assert np.all(sub1.l0[:, -Nu:] == -sc.domega_max) and np.all(sub1.h0[:, -Nu:] == sc.domega_max)
    np.testing.assert_array_equal(sub1.h0[:, :Nu] + ctrl.omega_prev[:, None], sc.omega_max)
    np.testing.assert_array_equal(sub1.l0[:, :Nu] + ctrl.omega_prev[:, None], -sc.omega_max)
    # the error rows are +-e_max around the free response
    assert np.all(sub.h0[:, Nu:-Nu] == sc.e_max) and np.all(sub.l0[:, Nu:-Nu] == -sc.e_max)


def test_speed_bound_binds_and_holds(paper):
    """The paper's case with v in [-1, 1] m/s: the bound is active (max |v| = 1.0) and never violated."""
    r = core.simulate(paper.with_preset_changes(limits={"v_max": 1.0, "v_min": -1.0}))
    s = metrics.summarize(r)
    assert abs(np.abs(r.v).max() - 1.0) < 1e-9
    assert (np.abs(r.v) > 1.0 - 1e-9).sum() >= 5          # it binds, over several steps
    assert s["violations"] == 0 and s["violations_by_limit"]["v"] == 0
    assert s["solver"]["deviations"]["steps_affected"] == 0   # reachable: solved as posed
    assert s["converged"]


# ---------------------------------------------------------------- the GPNN is the solver in the loop

@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_gpnn_run_never_calls_the_exact_solver(paper, monkeypatch, backend):
    from core import subqp
    from core import solvers

    def boom(*a, **k):
        raise AssertionError("solver: gpnn called the exact solver")
    monkeypatch.setattr(subqp, "solve_exact", boom)
    monkeypatch.setattr(solvers, "solve_exact", boom)
    monkeypatch.setattr(solvers, "solve_enumerate", boom)
    sc = paper.with_preset_changes(duration=3.0)
    sim = core.Simulation(sc)
    sim.controller = Controller(sc, backend=backend)
    r = sim.run()
    assert r.stopped is None and r.steps == 30 and r.iterations.sum() > 0


def test_exact_run_does_call_the_exact_solver(paper, monkeypatch):
    from core import subqp
    calls = []
    real = subqp.solve_exact
    monkeypatch.setattr(subqp, "solve_exact", lambda qp: calls.append(qp.batch) or real(qp))
    r = core.simulate(paper.with_preset_changes(duration=0.5, solver={"method": "exact"}))
    assert r.steps == 5 and len(calls) >= 2 * 5 and set(calls) == {paper.M}


# ---------------------------------------------------------------- the analysis against the controller

def _heading_jacobian(sc, eps=1e-6):
    """Finite differences of one closed-loop step of the implemented controller (hold) in the state
    x = (theta_i - theta_L, omega_i(k-1) - omega_L), around the leader's motion."""
    M, T = sc.M, sc.T
    leader = sc.leader_pose.copy()
    poses = sc.poses.copy()

    def step(x):
        ctrl = Controller(sc)
        ctrl.omega_prev = sc.omega_L + x[M:]
        p = poses.copy()
        p[:, 2] = leader[2] + x[:M]
        _, omega, _ = ctrl.step(p, leader)
        return np.concatenate([x[:M] + T * (omega - sc.omega_L), omega - sc.omega_L])
    J = np.empty((2 * M, 2 * M))
    for j in range(2 * M):
        d = np.zeros(2 * M)
        d[j] = eps
        J[:, j] = (step(d) - step(-d)) / (2 * eps)
    return J


def test_spectral_radius_matches_finite_differences_of_the_controller(paper):
    hold = paper.with_preset_changes(coordination={"scheme": "hold"})
    rho_fd = float(np.abs(np.linalg.eigvals(_heading_jacobian(hold))).max())
    rho = analyze(hold).heading_loop_spectral_radius
    assert abs(rho_fd - 1.6513) < 1e-3 and abs(rho - rho_fd) < 1e-6
    for R, side in ((134.0, 1), (134.2, -1)):          # crosses 1 at R = 134.09
        sc = hold.with_preset_changes(mpc={"R": R})
        rho_fd = float(np.abs(np.linalg.eigvals(_heading_jacobian(sc))).max())
        assert np.sign(rho_fd - 1) == side, (R, rho_fd)
        assert abs(analyze(sc).heading_loop_spectral_radius - rho_fd) < 1e-6


# ---------------------------------------------------------------- the other turning direction

def test_negative_turn_is_the_mirror_image(paper, paper_run):
    """omega_L < 0: the scene mirrored in the x axis (y, theta and the offsets' y negated) gives exactly
    the mirrored run (common sign s = -1, NOTES item 8), converged as the paper's."""
    d = paper.preset.model_dump(mode="json", exclude_none=True)
    for p in [d["leader"]] + d["followers"]:
        p["pose"][1], p["pose"][2] = -p["pose"][1], -p["pose"][2]
    for f in d["followers"]:
        f["offset"][1] = -f["offset"][1]
    d["leader"]["omega"] = -d["leader"]["omega"]
    sc = core.scenario_from_dict(d)
    assert sc.omega_L < 0
    r = core.simulate(sc)
    mirrored = r.poses * np.array([1.0, -1.0, -1.0])
    assert np.abs(mirrored - paper_run.poses).max() < 1e-9
    assert np.abs(r.omega + paper_run.omega).max() < 1e-9 and np.abs(r.v - paper_run.v).max() < 1e-9
    s = metrics.summarize(r)
    assert s["converged"] and abs(s["final"]["shape_error"] - 1.86e-3) < 0.02e-3


# ---------------------------------------------------------------- metrics on hand-built series

def test_shape_error_known_value():
    offsets = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    poses = np.zeros((2, 3, 3))
    poses[0, :, :2] = offsets + [5.0, -3.0]                 # the exact pattern, translated: 0
    poses[1, :, :2] = offsets
    poses[1, 1, :2] += [0.3, -0.1]                          # R2 off by (0.3, -0.1)
    poses[1, 2, :2] += [-0.2, 0.5]                          # R3 off by (-0.2, 0.5)
    e = metrics.shape_error(poses, offsets)
    # x: deviations 0, 0.3, -0.2 -> spread 0.5; y: 0, -0.1, 0.5 -> spread 0.6; inf-norm: 0.6
    assert e[0] == 0.0 and abs(e[1] - 0.6) < 1e-15


def test_settling_time_known_values():
    t = np.arange(6) * 0.5
    assert metrics.settling_time(t, np.array([5, 3, 0.5, 2, 0.5, 0.1]), 1.0) == 2.0      # last crossing
    assert metrics.settling_time(t, np.array([0.5, 0.1, 0.2, 0.1, 0.1, 0.0]), 1.0) == 0.0  # from the start
    assert metrics.settling_time(t, np.array([0.5, 0.1, 0.2, 0.1, 0.1, 1.0]), 1.0) is None  # not at the end
    assert metrics.settling_time(t, np.array([0.5, 1.0, 0.2, 0.1, 0.1, 0.1]), 1.0) == 1.0  # = tol is not below
    assert metrics.settling_time(t, np.array([0.5, np.nan, 0.2, 0.1, 0.1, 0.1]), 1.0) == 1.0   # NaN is not settled


def test_largest_and_consensus_error_known_values():
    e1 = np.array([[0.1, -0.4], [0.0, 0.0]])
    e2 = np.array([[[0.2, -0.3], [0.0, 0.1]], [[0.0, -0.05], [0.01, 0.0]]])
    np.testing.assert_array_equal(metrics.largest_error(e1, e2), [0.4, 0.05])
    np.testing.assert_array_equal(metrics.consensus_error(SimpleNamespace(e1=e1, e2=e2)), [0.4, 0.05])


def test_centroid_and_heading_error_known_values():
    offsets = np.array([[1.0, 0.0], [-1.0, 2.0]])
    poses = np.array([[2.0, 1.0, 0.1], [0.0, 3.0, 2 * np.pi - 0.2]])
    leader = np.array([1.0, 0.0, 0.0])
    # centroid (1, 2) - leader (1, 0) - mean offset (0, 1) = (0, 1)
    assert abs(metrics.centroid_error(poses, leader, offsets) - 1.0) < 1e-15
    assert abs(metrics.heading_error(poses, leader) - 0.2) < 1e-12       # wrapped, not 2 pi - 0.2


def _fake_result(v, w, z3, **lim):
    K, M = v.shape
    sc = SimpleNamespace(M=M, alpha=1.0, v_min=-1.0, v_max=1.0, omega_max=1.0, dv_max=0.5, domega_max=0.3)
    sc.__dict__.update(lim)
    z = np.zeros((K + 1, M, 3))
    z[:-1, :, 2] = z3
    return SimpleNamespace(scenario=sc, v=v, omega=w, z=z)


def test_limit_violations_known_counts():
    M = 2
    v = np.array([[0.5, 0.5], [0.5, 1.0 + 2e-9], [0.5, -1.0], [0.5, 0.5]])
    w = np.array([[0.2, 0.0], [0.4, 0.0], [0.6, 0.0], [1.0 + 1e-6, 0.9]])
    out = metrics.limit_violations(_fake_result(v, w, np.zeros((4, M))))
    # v: step 1 (1 + 2e-9 > 1 + 1e-9); omega: step 3; domega (0.3 per step, from omega(-1) = 0): step 3
    # (0.4 and 0.9 jumps); du2 = dv with z3 = 0: 0.5 = dv_max at step 0 is no violation, R2's jumps of
    # 0.5 + 2e-9, 2 + 2e-9 and 1.5 at steps 1, 2, 3 are
    assert out == {"v": 1, "omega": 1, "domega": 1, "du2": 3, "total_steps": 3, "du2_by_avoidance": 0}
    ok = metrics.limit_violations(_fake_result(v * 0 + 0.1, w * 0, np.zeros((4, M))))
    assert ok == {"v": 0, "omega": 0, "domega": 0, "du2": 0, "total_steps": 0, "du2_by_avoidance": 0}
    # the safety filter changed R2's speed at step 2: that jump is the filter's, counted apart
    r = _fake_result(v, w, np.zeros((4, M)))
    r.avoided = np.zeros((4, M), bool)
    r.avoided[2, 1] = True
    out = metrics.limit_violations(r)
    assert out["du2"] == 2 and out["du2_by_avoidance"] == 1 and out["total_steps"] == 2   # step 2 had only that
    # u2 = v - (1 + alpha^2) omega z3: constant v with a turn at z3 = 1 changes u2 by 2 * 0.25
    w2 = np.array([[0.0, 0.0], [0.25, 0.0], [0.25, 0.0], [0.25, 0.0]])
    out = metrics.limit_violations(_fake_result(np.full((4, M), 0.1), w2, np.ones((4, M)), dv_max=0.4,
                                                domega_max=1.0))
    assert out["du2"] == 1 and out["domega"] == 0     # u2 = 0.1, -0.4, -0.4, -0.4: the jump at step 1
    empty = metrics.limit_violations(_fake_result(np.zeros((0, M)), np.zeros((0, M)), np.zeros((0, M))))
    assert empty == {"v": 0, "omega": 0, "domega": 0, "du2": 0, "total_steps": 0, "du2_by_avoidance": 0}


def test_divergence_rule_known_cases():
    t = np.arange(20) * 0.1
    assert metrics.divergence(t, np.full(20, 0.5), 10.0) is None
    assert "exceeded e_max" in metrics.divergence(t, np.linspace(0.5, 11.0, 20), 10.0)
    # the first sample beyond e_max is named, with its value and time: 0.5 + 18 * 10.5 / 19 at t = 1.8 s
    assert metrics.divergence(t, np.linspace(0.5, 11.0, 20), 10.0) == \
        "a consensus error (10.4) exceeded e_max = 10 at t = 1.80 s"
    assert "grew" in metrics.divergence(t, np.linspace(0.5, 2.0, 20), 10.0)
    assert metrics.divergence(t[:5], np.linspace(0.5, 2.0, 5), 10.0) is None       # within the grace
    assert metrics.divergence(t, np.full(20, 0.5), 10.0, stopped="ran away") == "ran away"
    assert "non-finite" in metrics.divergence(t, np.r_[np.zeros(19), np.nan], 10.0)


# ---------------------------------------------------------------- figures plot the run's data

def _figures(monkeypatch, result):
    from app.outputs import figures
    figs = []
    monkeypatch.setattr(figures, "save_figure", lambda fig, fmt="png": figs.append(fig) or b"")
    figures.all_figures(result)
    return dict(zip(figures.FIGURE_NAMES, figs, strict=True))


def _line(ax, label):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(found) == 1, (label, [ln.get_label() for ln in ax.get_lines()])
    return found[0]


def test_figures_plot_the_runs_data(monkeypatch, paper):
    r = core.simulate(paper.with_preset_changes(duration=2.0))
    figs = _figures(monkeypatch, r)
    ax = figs["trajectories.png"].axes[0]
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)" and ax.get_legend() is not None
    ln = _line(ax, "leader path")
    np.testing.assert_array_equal(ln.get_xdata(), r.leader[:, 0])
    np.testing.assert_array_equal(ln.get_ydata(), r.leader[:, 1])
    for i in range(r.scenario.M):
        ln = _line(ax, f"R{i + 1}")
        np.testing.assert_array_equal(ln.get_xdata(), r.poses[:, i, 0])
        np.testing.assert_array_equal(ln.get_ydata(), r.poses[:, i, 1])
    legend = [tx.get_text() for tx in ax.get_legend().get_texts()]
    assert "leader path" in legend and "R1" in legend and "followers' centroid" in legend
    for name, data in (("velocities.png", r.v), ("angular_velocities.png", r.omega)):
        ax = figs[name].axes[0]
        assert ax.get_xlabel() == "t (s)" and ax.get_legend() is not None
        for i in range(r.scenario.M):
            ln = _line(ax, f"R{i + 1}")
            np.testing.assert_array_equal(ln.get_xdata(), r.t)
            np.testing.assert_array_equal(ln.get_ydata(), np.r_[data[:, i], data[-1, i]])
        lead = _line(ax, "leader").get_ydata()
        assert np.all(lead == (r.scenario.v_L if name == "velocities.png" else r.scenario.omega_L))
    axes = figs["errors.png"].axes
    for ax, series in zip(axes[:3], (r.e1, r.e2[:, :, 0], r.e2[:, :, 1]), strict=True):
        for i in range(r.scenario.M):
            np.testing.assert_array_equal(_line(ax, f"R{i + 1}").get_ydata(), series[:, i])
    ln = _line(axes[3], "largest |e1|, |e2|\n(all followers)")
    np.testing.assert_array_equal(ln.get_ydata(), metrics.consensus_error(r))
    assert axes[3].get_yscale() == "log" and axes[3].get_legend() is not None


# ---------------------------------------------------------------- QPs that cannot be solved as posed

def test_relax_chain_widens_to_the_reachable_edge_on_both_sides():
    lo = np.array([[-9.0, -9.0, -9.0], [1.0, 1.0, 1.0], [-1.0, -1.0, -1.0]])
    hi = np.array([[-5.0, -5.0, -5.0], [3.0, 3.0, 3.0], [1.0, 1.0, 1.0]])
    u_prev = np.array([0.0, 0.0, 0.5])
    lo2, hi2, relaxed = relax_chain(lo, hi, u_prev, -2.0, 2.0)
    assert relaxed.tolist() == [True, False, False]
    assert hi2[0].tolist() == [-2.0, -4.0, -5.0] and lo2[0].tolist() == [-9.0] * 3     # down as fast as allowed
    assert lo2[1].tolist() == [1.0] * 3 and hi2[1].tolist() == [3.0] * 3                # reachable: untouched
    lo3, hi3, relaxed = relax_chain(lo[1:], hi[1:], np.array([0.0, 0.0]), -0.5, 0.5)
    assert relaxed.tolist() == [True, False] and lo3[0].tolist() == [0.5, 1.0, 1.0]


INFEASIBLE = {"limits": {"e_max": 0.6, "dv_max": 0.01, "domega_max": 0.01}, "duration": 1.0}


def _infeasible(paper, scheme="exchange", **solver):
    return paper.with_preset_changes(coordination={"scheme": scheme}, solver=solver, **INFEASIBLE)


@pytest.mark.parametrize("scheme", ["exchange", "hold"])
def test_unsolvable_error_bounds_give_way_within_the_budget(paper, scheme):
    """Increments of 0.01 per step cannot keep the predicted errors within e_max = 0.6: the lateral QPs
    are infeasible as posed. Each is tried once within its step budget, then re-solved without its error
    rows; the step stays cheap (before: 200,000 iterations in each of 200 rounds, 28 s for one step)."""
    sc = _infeasible(paper, scheme)
    r = core.simulate(sc)
    d = metrics.deviations(r)
    assert d["unsolved_qps"][1] > 0 and d["dropped_error_rows"][1] > 0
    assert d["failed_qps"] == [0, 0]                       # without error rows every QP is solved
    assert r.residual.max() <= sc.solver_tol
    per_robot_step = r.iterations[:, 1] / sc.M
    assert r.iterations.max() <= 2 * sc.M * sc.iter_budget
    assert per_robot_step.max() < 2 * sc.iter_budget
    assert r.unsolved.max() <= sc.M                        # once per robot and step: the rows stay dropped
    # the rows dropped: 2N per robot whose QP failed as posed, or whose measured error was at e_max already
    beyond = (~(np.abs(r.e2[:-1]).max(axis=2) < sc.e_max)).sum(axis=1)
    assert np.array_equal(r.dropped_rows[:, 1], 2 * sc.N * (r.unsolved[:, 1] + beyond))
    assert (beyond > 0).any() and (r.unsolved[:, 1] > 0).any()


def test_budget_is_per_step_and_counted(paper):
    """A small step budget: QPs that need more are marked unsolved, their error rows give way, and a
    budget too small even for that leaves failed QPs that the summary and the CLI text report."""
    sc = paper.with_preset_changes(duration=1.0, solver={"step_budget": 3})
    r = core.simulate(sc)
    d = metrics.deviations(r)
    assert r.max_iterations.max() <= 2 * 3
    assert sum(d["unsolved_qps"]) > 0 and sum(d["failed_qps"]) > 0 and d["steps_affected"] > 0
    s = metrics.summarize(r)
    assert s["solver"]["deviations"] == d
    from core.metrics import deviation_text
    assert "NOT SOLVED" in deviation_text(d) and "not solved as posed" in deviation_text(d)
    assert "every QP solved as posed" in deviation_text(metrics.deviations(core.simulate(
        paper.with_preset_changes(duration=1.0))))


@pytest.mark.parametrize("case", ["infeasible", "budget"])
def test_policy_is_the_same_on_both_backends(paper, case):
    # infeasible: a budget of 5000 (the feasible QPs need < 200) keeps the numpy run short (7.6 s with 200,000)
    sc = _infeasible(paper, step_budget=5000) if case == "infeasible" else paper.with_preset_changes(
        duration=1.0, solver={"step_budget": 40})
    out = {}
    for backend in ("numpy", "numba"):
        sim = core.Simulation(sc)
        sim.controller = Controller(sc, backend=backend)
        out[backend] = sim.run()
    a, b = out["numpy"], out["numba"]
    assert np.abs(a.poses - b.poses).max() < 1e-8
    for name in ("unsolved", "failed", "dropped_rows", "relaxed", "relaxed_rows", "rounds"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.abs(a.iterations - b.iterations).max() <= 0.01 * np.abs(b.iterations).max() + 10
    assert a.unsolved.sum() > 0 and (case == "budget" or a.dropped_rows.sum() > 0)   # the policy did act


def test_exact_solver_follows_the_same_policy(paper):
    sc = _infeasible(paper, "hold", method="exact")
    r = core.simulate(sc)
    g = core.simulate(_infeasible(paper, "hold"))
    assert np.array_equal(r.unsolved, g.unsolved) and np.array_equal(r.dropped_rows, g.dropped_rows)
    assert r.failed.sum() == 0 and np.abs(r.poses - g.poses).max() < 1e-6


def test_exact_retry_iterations_add_up(paper, monkeypatch):
    """A DAQP solve that fails as posed and its retry without error rows: the step counts both."""
    from core import subqp
    real = subqp.solve_exact
    total = {"it": 0, "calls": 0}

    def counted(qp):
        sol = real(qp)
        total["it"] += int(sol.iterations.sum())
        total["calls"] += 1
        return sol
    monkeypatch.setattr(subqp, "solve_exact", counted)
    r = core.simulate(_infeasible(paper, "hold", method="exact").with_preset_changes(duration=0.3))
    assert r.unsolved.sum() > 0 and total["calls"] > 2 * r.steps          # retries happened
    assert int(r.iterations.sum()) == total["it"]


def test_relaxed_rows_count_only_the_widened_rows(paper):
    """Robot 1 starts at omega = 5 with omega in [-1, 1] and increments of 1: its two upper rows are
    widened (to 4, 3), nothing else: relaxed_rows 2, relaxed 1."""
    ctrl = Controller(paper, backend="numpy")
    M, Nu = paper.M, paper.Nu
    u_prev = np.zeros(M)
    u_prev[0] = 5.0
    info = StepInfo()
    sub = ctrl._sub(ctrl.S1, ctrl.H1, ctrl.A1, np.full((M, Nu), -1.0), np.full((M, Nu), 1.0), u_prev, 1.0,
                    np.ones(M, dtype=bool), info, 0)
    assert info.relaxed == [1, 0] and info.relaxed_rows == [2, 0]
    assert (sub.h0[0, :Nu] + 5.0).tolist() == [4.0, 3.0] and (sub.h0[1:, :Nu] == 1.0).all()


def test_hold_reports_no_plan_change_and_numba_missing_is_named(paper, monkeypatch):
    from core import kernels
    sc = paper.with_preset_changes(coordination={"scheme": "hold"}, mpc={"R": 1000.0})
    _, _, info = Controller(sc, backend="numpy").step(sc.poses, sc.leader_pose)
    assert info.plan_change == [0.0, 0.0] and info.rounds == [1, 1]
    monkeypatch.setattr(kernels, "HAVE_NUMBA", False)
    with pytest.raises(RuntimeError, match="^numba is not installed$"):
        Controller(sc, backend="numba")


def test_error_rows_at_e_max_are_dropped_and_counted(paper):
    """Measured errors already beyond e_max: the rows give way before solving (no failed attempt)."""
    sc = paper.with_preset_changes(limits={"e_max": 0.35}, duration=0.3)
    r = core.simulate(sc)
    e0 = np.abs(r.e2[0]).max(axis=1)
    assert r.dropped_rows[0, 1] == 2 * sc.N * int((e0 >= 0.35).sum()) > 0
    assert r.unsolved[0, 1] == 0


def test_stat_fields_are_recorded_in_history_and_result(paper):
    sim = core.Simulation(_infeasible(paper))
    infos = [sim.step() for _ in range(4)]
    for name in ("relaxed_rows", "dropped_rows", "failed", "unsolved", "residual"):
        h = sim.history(name)
        assert h.shape == (4, 2)
        assert np.array_equal(h, [getattr(i, name) for i in infos]), name
        assert np.array_equal(getattr(sim.result(), name), h)


def test_residual_and_unsolved_cover_every_round(paper, monkeypatch):
    """The step's residual is the largest over its rounds, unsolved the sum: not the last round's."""
    from core import subqp
    sc = paper.with_preset_changes(duration=0.1, solver={"method": "exact"})
    real = subqp.solve_exact
    n = {"k": 0}

    def fake(qp):
        sol = real(qp)
        n["k"] += 1
        if n["k"] == 2:                       # the heading subsystem's second round: a bad residual
            sol.residual[:] = 1e-3
        return sol
    monkeypatch.setattr(subqp, "solve_exact", fake)
    r = core.simulate(sc)
    assert r.rounds[0, 0] > 2 and r.residual[0, 0] == 1e-3


def test_hold_r10_account(paper):
    """docs/METHOD.md, 'the hold, R = 10 case': GPNN and DAQP meet the first unreachable bound at the same step
    (45) and widen the same rows at the same steps; they differ by the solver tolerance, amplified by
    the unstable loop (2e-6 m at step 60, 1e-5 m at step 70, then about x1.2 per step)."""
    hold = core.load_preset(Path(__file__).resolve().parents[1] / "presets" / "paper-hold.json")
    hold = hold.with_preset_changes(duration=10.0)
    g = core.simulate(hold)
    x = core.simulate(hold.with_preset_changes(solver={"method": "exact"}))
    first = [int(np.flatnonzero(r.relaxed.any(axis=1))[0]) for r in (g, x)]
    assert first == [45, 45]
    assert np.array_equal(g.relaxed_rows, x.relaxed_rows) and g.unsolved.sum() == x.unsolved.sum() == 0
    gap = np.abs(g.poses - x.poses).max(axis=(1, 2))
    assert gap[:61].max() < 2e-6 and gap[:71].max() < 1e-5 and gap[100] > 1e-4
    d = metrics.deviations(g)
    assert d["first_step"] == 45 and d["dropped_error_rows"] == [0, 0] and d["failed_qps"] == [0, 0]
    # a tolerance effect, not a fallback: the GPNN at tolerance 1e-12 is ~100x closer to DAQP at every step
    fine = core.simulate(hold.with_preset_changes(solver={"tol": 1e-12}))
    gap12 = np.abs(fine.poses - x.poses).max(axis=(1, 2))
    assert (gap12[30:100] < 0.05 * gap[30:100]).all() and gap12[60] < 5e-8


# ---------------------------------------------------------------- the bundled presets are unchanged

BEFORE = {   # measured before the step budget and the infeasibility policy (commit 707708f), numba backend
    "paper-section-vi.json": dict(shape=0.0018558896058276098, settle=(18.3, 29.900000000000002), iterations=24192,
                                  rounds=22511, max_it=127, vmax=3.247262033779965),
    "paper-hold-r1000.json": dict(shape=0.0023328919043041907, settle=(18.7, None), iterations=0, rounds=600,
                                  max_it=0, vmax=2.223463395556482),
}


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_paper_presets_unchanged_by_the_policy(name):
    sc = core.load_preset(Path(__file__).resolve().parents[1] / "presets" / name)
    assert sc.step_budget is None and sc.iter_budget == sc.max_iter
    r = core.simulate(sc)
    s = metrics.summarize(r)
    b = BEFORE[name]
    assert s["final"]["shape_error"] == b["shape"]
    assert (s["settling_time"]["1e-2"], s["settling_time"]["1e-3"]) == b["settle"]
    assert s["solver"]["iterations"] == b["iterations"] and s["solver"]["rounds"] == b["rounds"]
    assert s["solver"]["max_iterations_one_qp"] == b["max_it"] and s["max"]["v"] == b["vmax"]
    assert s["solver"]["deviations"]["steps_affected"] == 0
    assert json.loads(sc.preset.to_json()).get("solver", {}).get("step_budget") is None


def test_summary_reports_the_last_sample_under_its_names(paper):
    """summarize's 'final' block is the last sample's metrics, 'max' the peaks, under the documented keys."""
    r = core.simulate(paper.with_preset_changes(duration=1.0))
    s = metrics.summarize(r)
    fin = s["final"]
    assert set(fin) == {"e1_max", "e2_max", "shape_error", "centroid_error", "heading_error"}
    assert fin["e1_max"] == float(np.abs(r.e1[-1]).max()) != float(np.abs(r.e1[-2]).max())
    assert fin["e2_max"] == float(np.abs(r.e2[-1]).max()) != float(np.abs(r.e2[-2]).max())
    he = metrics.heading_error(r.poses, r.leader)
    assert fin["heading_error"] == float(he[-1]) and he[-1] != he[-2] and he[-1] != he[1]
    assert float(metrics.heading_error(r.poses[-1], r.leader[-2])) != fin["heading_error"]
    assert set(s["max"]) == {"v", "omega", "dv", "domega"}
    assert s["max"]["omega"] == float(np.abs(r.omega).max())
    assert s["max"]["dv"] == float(np.abs(np.diff(np.vstack([np.zeros((1, r.scenario.M)), r.v]), axis=0)).max())


def test_summary_keys_and_values_as_documented(paper):
    """summary.json's top-level and solver keys (docs/CLI.md, docs/METHOD.md), each with the run's own value."""
    r = core.simulate(paper.with_preset_changes(duration=1.0))
    an = analyze(paper)
    s = metrics.summarize(r, an)
    assert {"name", "followers", "steps", "duration_s", "scheme", "spanning_tree", "converged", "diverged",
            "diverged_reason", "final", "settling_time", "max", "violations", "violations_by_limit", "solver",
            "analysis", "safety", "wall_time_s"} == set(s)
    assert s["duration_s"] == float(r.t[-1]) == 1.0 and s["spanning_tree"] is an.spanning_tree is True
    assert s["followers"] == paper.M and s["steps"] == r.steps == 10 and s["scheme"] == "exchange"
    so = s["solver"]
    assert {"method", "iterations", "iterations_per_step", "max_iterations_one_qp", "rounds", "rounds_per_step",
            "relaxed_qps", "unsolved_qps", "max_residual", "deviations"} == set(so)
    assert {"relaxed_input_rows", "relaxed_qps", "dropped_error_rows", "unsolved_qps", "failed_qps",
            "steps_affected", "first_step"} == set(so["deviations"])
    assert so["method"] == "gpnn" and so["iterations"] == int(r.iterations.sum()) > 0
    assert so["rounds_per_step"] == [float(x) for x in r.rounds.sum(axis=0) / r.steps]
    assert so["max_residual"] == float(r.residual.max())
    assert s["analysis"]["heading_loop_spectral_radius"] == an.heading_loop_spectral_radius
    # the safety line carries what avoidance did when the section has avoidance
    text = metrics.safety_text({"text": "no contact", "avoidance": {"speed_changes": 3, "steps": 2,
                                                                    "slack_steps": 1, "max_slack": 0.25}})
    assert text == ("no contact; avoidance changed 3 speeds in 2 steps, slack used in 1 steps (largest 0.25 m)")
    assert metrics.safety_text({"text": "no contact", "avoidance": None}) == "no contact"


def test_summary_of_a_run_not_yet_started(paper):
    """A Simulation's record before its first step summarises to zeros, not an error."""
    s = metrics.summarize(core.Simulation(paper).result())
    assert s["steps"] == 0 and s["duration_s"] == 0.0
    assert s["solver"]["max_iterations_one_qp"] == 0 and s["solver"]["max_residual"] == 0.0
    assert s["max"] == {"v": 0.0, "omega": 0.0, "dv": 0.0, "domega": 0.0} and s["violations"] == 0


def test_safety_block_with_obstacles_and_slack_counts():
    """squeeze-two-obstacles (bodies, two obstacles, avoidance): the obstacle clearance is reported, and
    slack_steps counts the entries where the filter needed slack, not every entry."""
    sc = core.load_preset(Path(__file__).resolve().parents[1] / "presets" / "squeeze-two-obstacles.json")
    r = core.simulate(sc)
    s = metrics.summarize(r)["safety"]
    assert s["min_obstacle_clearance"] is not None and s["min_obstacle_clearance"] > 0
    a = s["avoidance"]
    slack = np.asarray(r.slack)
    assert a["slack_steps"] == int((slack > 0).sum()) < slack.size
    assert a["max_slack"] == float(slack.max()) and a["speed_changes"] == int(np.asarray(r.avoided).sum()) > 0
