"""summary.json and the CLI's lines checked against what they say (issue 12), computed here by hand from the
run's own arrays: the largest increments, the iterations per step, the convergence rule with one criterion
failing, the analysis block, and the text lines on the network and on the QPs as posed."""
from __future__ import annotations

import copy

import numpy as np

import core
from core import metrics
from core.analysis import analyze


def test_max_increments_and_iterations_per_step_are_the_runs(paper):
    r = core.simulate(paper.with_preset_changes(duration=3.0))
    s = metrics.summarize(r)
    zero = np.zeros((1, r.scenario.M))
    assert s["max"]["dv"] == float(np.abs(np.diff(np.vstack([zero, r.v]), axis=0)).max())
    assert s["max"]["domega"] == float(np.abs(np.diff(np.vstack([zero, r.omega]), axis=0)).max())
    np.testing.assert_allclose(s["solver"]["iterations_per_step"], r.iterations.sum(axis=0) / r.steps, rtol=1e-15)
    assert len(s["solver"]["iterations_per_step"]) == 2 and s["solver"]["iterations_per_step"][1] > 0


def test_iterations_per_step_of_a_one_step_run(paper):
    r = core.simulate(paper.with_preset_changes(duration=0.1))
    assert r.steps == 1
    s = metrics.summarize(r)
    np.testing.assert_array_equal(s["solver"]["iterations_per_step"], r.iterations.sum(axis=0).astype(float))
    np.testing.assert_array_equal(s["solver"]["rounds_per_step"], r.rounds.sum(axis=0).astype(float))


def test_converged_needs_the_shape_as_well_as_the_errors_and_the_centroid(paper_run):
    assert metrics.summarize(paper_run)["converged"]
    r = copy.copy(paper_run)
    r.poses = paper_run.poses.copy()
    r.poses[-1, 0, 0] += 0.2          # two followers moved apart, the centroid where it was
    r.poses[-1, 1, 0] -= 0.2
    s = metrics.summarize(r)
    assert s["final"]["shape_error"] > 0.05 and s["final"]["centroid_error"] < 1e-2
    assert s["final"]["e1_max"] < 1e-2 and s["final"]["e2_max"] < 1e-2       # the recorded errors are unchanged
    assert not s["converged"]
    r.poses[-1, :, 0] += 0.5          # and the whole team off its place: the shape holds, the centroid does not
    r.poses[-1, 0, 0] -= 0.2
    r.poses[-1, 1, 0] += 0.2
    s = metrics.summarize(r)
    assert s["final"]["shape_error"] < 1e-2 and s["final"]["centroid_error"] > 0.1 and not s["converged"]


def test_analysis_block_carries_the_analysis(paper, paper_run):
    a = analyze(paper)
    block = metrics.summarize(paper_run, a)["analysis"]
    assert block["heading_loop_spectral_radius"] == a.heading_loop_spectral_radius
    assert block["exchange_iteration_radius"] == a.exchange_iteration_radius
    assert block["lateral_decay_rate"] == a.lateral_decay_rate


def test_network_line_says_the_counts():
    net = {"sent": 700, "delivered": 490, "lost": 210, "lost_fraction": 0.3, "out_of_range": 12, "max_age": 4,
           "time_without_spanning_tree": 2.25}
    assert metrics.network_text(net) == ("network: 700 messages sent, 490 delivered, 210 lost (30.0%, 12 out of "
                                         "range); oldest message used 4 periods old; no spanning tree for 2.2 s")


def test_deviation_line_says_the_counts_per_subsystem():
    none = {"steps_affected": 0}
    assert metrics.deviation_text(none) == "every QP solved as posed (no bound widened or dropped)"
    d = {"steps_affected": 7, "first_step": 45, "relaxed_input_rows": [0, 12], "dropped_error_rows": [3, 0],
         "unsolved_qps": [1, 2], "failed_qps": [0, 0]}
    assert metrics.deviation_text(d) == ("7 steps deviated, from step 45 (heading / lateral): 0 / 12 input-bound rows "
                                         "widened to the reachable edge, 3 / 0 error-bound rows dropped, 1 / 2 QPs not "
                                         "solved as posed")
    d["failed_qps"] = [0, 1]
    assert metrics.deviation_text(d).endswith(", 0 / 1 NOT SOLVED even without their error bounds "
                                              "(inputs from unconverged iterates)")


# ---------------------------------------------------------------- hand-built series with known answers

def _series(v, w, z3, alpha=1.0, **lim):
    from types import SimpleNamespace
    K, M = v.shape
    sc = SimpleNamespace(M=M, alpha=alpha, v_min=-1.0, v_max=1.0, omega_max=1.0, dv_max=0.5, domega_max=0.3)
    sc.__dict__.update(lim)
    z = np.zeros((K + 1, M, 3))
    z[:-1, :, 2] = z3
    return SimpleNamespace(scenario=sc, v=v, omega=w, z=z)


def test_u2_increments_use_one_plus_alpha_squared():
    """u2 = v - (1 + alpha^2) omega z3 (12): with alpha = 2, omega = 0.2 and z3 from 0 to 0.4 the increment
    is 5 x 0.08 = 0.4 <= dv_max = 0.5 (with alpha^3 it would be 0.72, a violation)."""
    v, w = np.zeros((2, 1)), np.full((2, 1), 0.2)
    z3 = np.array([[0.0], [0.4]])
    assert metrics.limit_violations(_series(v, w, z3, alpha=2.0))["du2"] == 0
    assert metrics.limit_violations(_series(v, w, z3, alpha=2.0, dv_max=0.39))["du2"] == 1


def test_a_limit_reached_within_the_tolerance_is_not_a_violation():
    tol = metrics.VIOLATION_TOL
    at = np.array([[1.0 + tol, 0.0], [-1.0 - tol, 0.0]])           # v exactly at v_max + tol, then v_min - tol
    assert metrics.limit_violations(_series(at, np.zeros((2, 2)), np.zeros((2, 2)), dv_max=5.0))["v"] == 0
    w = np.array([[0.3 + tol, 0.3 + 0.5 * tol], [0.6 + 1.5 * tol, 0.6 + tol]])   # domega 0.3 + tol at most
    out = metrics.limit_violations(_series(np.zeros((2, 2)), w, np.zeros((2, 2)), omega_max=0.6 + tol))
    assert out["omega"] == 0 and out["domega"] == 0
    u = np.array([[0.5 + tol, 0.25 * tol]])                        # du2 = v: exactly dv_max + tol
    assert metrics.limit_violations(_series(u, np.zeros((1, 2)), np.zeros((1, 2)), v_max=2.0))["du2"] == 0
    w2 = np.array([[0.3 + 2 * tol, 0.0]])
    assert metrics.limit_violations(_series(np.zeros((1, 2)), w2, np.zeros((1, 2))))["domega"] == 1


def test_settling_at_the_last_sample_and_never():
    t = np.arange(5) * 0.1
    assert metrics.settling_time(t, np.array([1.0, 1.0, 1.0, 1.0, 0.0]), 0.5) == t[-1]
    assert metrics.settling_time(t, np.array([0.0, 0.0, 0.0, 0.0, 1.0]), 0.5) is None
    assert metrics.settling_time(t, np.zeros(5), 0.5) == 0.0


def test_divergence_rule_on_hand_built_series():
    t = np.arange(20) * 0.1
    assert metrics.divergence(t, np.r_[1.0, np.nan], 5.0) == "non-finite consensus errors"
    assert metrics.divergence(t, np.full(20, 5.0), 5.0, start=5.0) is None             # at e_max, not beyond
    assert metrics.divergence(t, np.r_[5.0, 4.0], 5.0) is None
    grow = np.r_[np.full(18, 0.1), 0.5, 0.1]           # the last tenth is 2 samples: the 0.5 counts
    assert "grew from 0.1 to 0.5" in metrics.divergence(t, grow, 5.0)
    t15 = t[:15]
    late = np.r_[np.full(13, 0.1), 0.5, 0.1]           # 15 samples: the last tenth is the last one alone
    assert metrics.divergence(t15, late, 5.0) is None
    assert metrics.divergence(t15, np.r_[np.full(14, 0.1), 0.2], 5.0) is None    # 2 x start is not beyond
    assert metrics.divergence(t15, late, 5.0, stopped="the engine stopped") == "the engine stopped"


def test_diverged_passes_the_engines_reason(paper_run):
    r = copy.copy(paper_run)
    r.stopped = "QP not solved"
    assert metrics.diverged(r) == (True, "QP not solved")
    assert metrics.summarize(r)["diverged_reason"] == "QP not solved"


# ---------------------------------------------------------------- the optional blocks of the summary

def test_network_block_is_the_runs_report(paper):
    r = core.simulate(paper.with_preset_changes(duration=2.0, network={"loss": 0.3, "seed": 3}))
    s = metrics.summarize(r)
    assert s["network"] == {k: r.network[k] for k in metrics.NETWORK_KEYS} and s["network"]["lost"] > 0
    assert "network" not in metrics.summarize(core.simulate(paper.with_preset_changes(duration=0.5)))


def test_avoidance_block_counts_from_the_record():
    from core.scenario import load_preset
    sc = load_preset(core.__file__.replace("core/__init__.py", "presets/paper-bodies.json"))
    r = core.simulate(sc.with_preset_changes(duration=6.0))
    a = metrics.summarize(r)["safety"]["avoidance"]
    avoided, slack = np.asarray(r.avoided), np.asarray(r.slack)
    assert a == {"steps": int(avoided.any(axis=1).sum()), "speed_changes": int(avoided.sum()),
                 "max_slack": float(slack.max(initial=0.0)), "slack_steps": int((slack > 0).sum()),
                 "du2_overrides": metrics.limit_violations(r)["du2_by_avoidance"],
                 "slack_robots": [f"R{i + 1}" for i in np.flatnonzero(r.slacked.any(axis=0))],
                 "slack_clusters": [{"t": float(r.t[k]), "robots": [f"R{i + 1}" for i in np.flatnonzero(r.slacked[k])]}
                                    for k in np.flatnonzero(r.slacked.any(axis=1))[:10]],
                 "plan_at_limits": [{"t": float(r.t[k]),
                                     "robots": [f"R{i + 1}" for i in np.flatnonzero(r.plan_limited[k])]}
                                    for k in np.flatnonzero(r.plan_limited.any(axis=1))[:10]],
                 "plan_at_limits_steps": int(r.plan_limited.any(axis=1).sum())}
    assert a["steps"] >= 2 and a["speed_changes"] >= a["steps"]     # more than one step changed


def test_analysis_block_names_the_unreachable_followers(paper):
    from core.scenario import load_preset
    sc = load_preset(core.__file__.replace("core/__init__.py", "presets/no-spanning-tree.json"))
    an = analyze(sc)
    block = metrics.summarize(core.simulate(sc.with_preset_changes(duration=0.5)), an)["analysis"]
    assert block["unreachable_followers"] == an.unreachable and len(an.unreachable) > 0
    assert block["transient_gain"] == (an.transient_gain if np.isfinite(an.transient_gain) else None)
