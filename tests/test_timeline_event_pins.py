"""Pins for core/timeline.py's survivors of the seeded mutation sample (issue 22; docs/NETWORK.md "Mutation
testing of the network and the timeline"): what an edge event writes, and the leader's twist each phase
reports."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from core.graph import pinned_laplacian
from core.scenario import scenario_from_dict
from core.timeline import phase_analysis, phase_lines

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
    phases = phase_analysis(sc)
    assert [p["leader"] for p in phases] == [{"v": PAPER["leader"]["v"], "omega": PAPER["leader"]["omega"]},
                                             {"v": 0.6, "omega": -0.3}, {"v": 0.25, "omega": 0.0}]
    assert [p["changes"] for p in phases] == [[], ["leader v = 0.6 m/s, omega = -0.3 rad/s"],
                                              ["leader v = 0.25 m/s, omega = 0 rad/s"]]
    # the CLI's lines: each with its phase's heading loop spectral radius, to 3 decimals
    for p, line in zip(phases, phase_lines(phases), strict=True):
        assert p["heading_loop_spectral_radius"] is not None
        assert f"heading radius {p['heading_loop_spectral_radius']:.3f}, lateral decay" in line


def test_a_phase_with_every_follower_failed_has_nobody_unreachable():
    # nobody left to reach: no follower is unreachable, so the phase does not count as one without a tree
    sc = scenario_from_dict(_paper(duration=3.0, events=[{"t": 1.0, "fail": i} for i in range(1, 6)]))
    last = phase_analysis(sc)[-1]
    assert last["failed_followers"] == [1, 2, 3, 4, 5] and last["unreachable_followers"] == []
    assert last["spanning_tree"] is True and last["heading_loop_spectral_radius"] is None


def _by_hand(result, k0: int, k1: int, start: float):
    """(final error, settling time after start or None) of record samples k0..k1-1, from e1, e2 directly."""
    err = [max(np.abs(result.e1[k]).max(), np.abs(result.e2[k]).max()) for k in range(k0, k1)]
    bad = [n for n, e in enumerate(err) if not e < 1e-2]
    if not bad:
        settle = float(result.t[k0]) - start
    elif bad[-1] + 1 < len(err):
        settle = float(result.t[k0 + bad[-1] + 1]) - start
    else:
        settle = None
    return err[-1], settle


def test_each_phases_final_error_and_settling_time_are_those_of_its_samples():
    import core
    from core.timeline import phase_summary
    sched = [{"t": 12.0, "v": 0.5, "omega": 0.25}]
    sc = scenario_from_dict(_paper(duration=24.0, leader={**PAPER["leader"], "schedule": sched}))
    r = core.simulate(sc)
    phases, lost = phase_summary(r)
    assert [p["start_step"] for p in phases] == [0, 120]
    settled = 0
    for p, (k0, k1) in zip(phases, [(0, 120), (120, len(r.t))], strict=True):
        final, settle = _by_hand(r, k0, k1, p["start"])
        assert p["final_error"] == final
        if settle is None:
            assert p["settling_time"] is None
        else:
            settled += 1
            assert abs(p["settling_time"] - settle) < 1e-9
    assert settled >= 1
    # a Result without a cut-off record (the field is optional) has the same phases as one where nobody
    # was ever cut off
    from dataclasses import replace
    assert not r.cut_off.any()
    assert phase_summary(replace(r, cut_off=None)) == (phases, lost)


def test_the_notes_of_a_change_after_the_end_and_one_off_the_grid_say_what_happens():
    d = _paper(duration=30.0, events=[{"t": 45.0, "fail": 1}, {"t": 2.04, "pin": 1, "weight": 0.5}])
    notes = scenario_from_dict(d).timeline.notes
    assert notes == ("events.0: t = 45 s is at or after the end of the run (30 s); it does nothing",
                     "events.1: t = 2.04 s is not on the sampling grid (T = 0.1 s); it is rounded to 2 s")
