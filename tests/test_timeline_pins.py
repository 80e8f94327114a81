"""Pins for core/timeline.py's survivors of mutation testing (issue 22; README "Mutation testing")."""
from __future__ import annotations

import numpy as np


def test_leader_path_stops_at_the_sample_asked_for(paper):
    # K < the run's steps, across a schedule change at 2 s (sample 20): the first K + 1 rows of the
    # whole path, exactly, and no more
    sc = paper.with_preset_changes(leader={"pose": list(paper.preset.leader.pose), "v": 0.4, "omega": 0.2,
                                           "schedule": [{"t": 2.0, "v": 0.6, "omega": -0.3}]})
    tl = sc.timeline
    pose0 = np.asarray(paper.preset.leader.pose, float)
    whole = tl.leader_path(pose0)
    assert whole.shape == (sc.steps + 1, 3)
    for K in (5, 20, 33):
        part = tl.leader_path(pose0, K)
        assert part.shape == (K + 1, 3)
        np.testing.assert_array_equal(part, whole[:K + 1])


def test_leader_path_of_no_step_is_the_start_pose(paper):
    # K = 0: every schedule entry is empty; the last one still writes the start pose (a change at 2 s, at 0 s)
    pose0 = np.asarray(paper.preset.leader.pose, float)
    for sched in ([{"t": 2.0, "v": 0.6, "omega": -0.3}], [{"t": 0.0, "v": 0.6, "omega": -0.3}]):
        sc = paper.with_preset_changes(leader={"pose": list(paper.preset.leader.pose), "v": 0.4, "omega": 0.2,
                                               "schedule": sched})
        np.testing.assert_array_equal(sc.timeline.leader_path(pose0, 0), pose0[None])
