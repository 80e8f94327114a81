"""Pins for core/timeline.py's survivors of the seeded mutation sample (issue 22; docs/NETWORK.md "Mutation
testing of the network and the timeline"): what an edge event writes, and the leader's twist each phase
reports."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from core.graph import pinned_laplacian
from core.scenario import scenario_from_dict
from core.timeline import phase_analysis

PAPER = json.loads((Path(__file__).resolve().parents[1] / "presets" / "paper-section-vi.json").read_text())


def _paper(**changes) -> dict:
    d = json.loads(json.dumps(PAPER))
    d.update(changes)
    return d


def test_an_edge_event_sets_a_ij_of_the_receiver_i_and_the_sender_j():
    # edge [j, i] = [2, 4] with weight 0.7: R4 hears R2 from 1 s on, a_42 = 0.7 (0-based A[3, 1]); nothing
    # else of A changes, and F is the pinned Laplacian of the new A (hand-built here)
    sc = scenario_from_dict(_paper(duration=3.0, events=[{"t": 1.0, "edge": [2, 4], "weight": 0.7}]))
    before, after = sc.timeline.at_step(sc, 9), sc.timeline.at_step(sc, 10)
    want = np.array(sc.A, float)
    want[3, 1] = 0.7
    np.testing.assert_array_equal(before.A, sc.A)
    np.testing.assert_array_equal(after.A, want)
    np.testing.assert_array_equal(np.diag(after.A), 0.0)
    np.testing.assert_array_equal(after.F, np.diag(want.sum(axis=1)) - want + np.diag(sc.B))
    np.testing.assert_array_equal(after.F, pinned_laplacian(want, np.asarray(sc.B, float)))


def test_each_phase_reports_the_leaders_twist_in_force():
    sched = [{"t": 1.0, "v": 0.6, "omega": -0.3}, {"t": 2.0, "v": 0.25, "omega": 0.0}]
    sc = scenario_from_dict(_paper(duration=3.0, leader={**PAPER["leader"], "schedule": sched}))
    got = [p["leader"] for p in phase_analysis(sc)]
    assert got == [{"v": PAPER["leader"]["v"], "omega": PAPER["leader"]["omega"]},
                   {"v": 0.6, "omega": -0.3}, {"v": 0.25, "omega": 0.0}]
