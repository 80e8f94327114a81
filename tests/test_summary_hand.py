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
    assert metrics.network_text(net) == ("network: 700 messages sent, 490 delivered, 210 lost (30.0%, 12 out of range); "
                                         "oldest message used 4 periods old; no spanning tree for 2.2 s")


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
