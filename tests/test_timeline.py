"""A scenario that changes over time (core.timeline): neutral values bit for bit, the run before the first
change identical to the unchanged run, the leader's path against the closed-form arcs, the sign switch
against the transform, failed robots in trajectory.csv, the phases against the analysis, validation."""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

from app import cli
from app.outputs.files import trajectory_csv
from core import PresetError, Simulation, parse_preset, scenario_from_dict, simulate
from core.analysis import analyze
from core.graph import unreachable_followers
from core.metrics import summarize
from core.model import transform
from core.timeline import phase_analysis

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "presets"
PAPER = json.loads((PRESETS / "paper-section-vi.json").read_text())
RESULT_ARRAYS = ("t", "poses", "leader", "z", "zL", "e1", "e2", "v", "omega", "iterations", "rounds", "residual")


def paper(duration=None, schedule=None, events=None) -> dict:
    d = json.loads(json.dumps(PAPER))
    if duration is not None:
        d["duration"] = duration
    if schedule is not None:
        d["leader"]["schedule"] = schedule
    if events is not None:
        d["events"] = events
    return d


def preset(name: str, **changes) -> dict:
    d = json.loads((PRESETS / f"{name}.json").read_text())
    d.update(changes)
    return d


@pytest.fixture(scope="module")
def plain():
    """The paper's case as it runs without any timeline (30 s)."""
    sc = scenario_from_dict(paper())
    return sc, simulate(sc)


# ---------------------------------------------------------------- neutral values

def test_empty_schedule_and_events_leave_the_run_bit_for_bit(plain):
    sc0, r0 = plain
    sc = scenario_from_dict(paper(schedule=[], events=[]))
    assert sc.timeline is None and sc0.timeline is None
    sim = Simulation(sc)
    assert sim.scenario is sc                    # no phase scenario is made: the code path is today's
    r = sim.run()
    for name in RESULT_ARRAYS:
        assert np.array_equal(getattr(r0, name), getattr(r, name)), name
    assert trajectory_csv(r) == trajectory_csv(r0)
    s0, s = summarize(r0), summarize(r)
    assert "phases" not in s0 and "phases" not in s
    s0.pop("wall_time_s"), s.pop("wall_time_s")
    assert s == s0


def test_changes_after_the_end_do_nothing_and_are_mentioned(plain):
    _, r0 = plain
    d = paper(schedule=[{"t": 30.0, "v": 1.0, "omega": -1.0}], events=[{"t": 45.0, "fail": 1}])
    sc = scenario_from_dict(d)
    assert any("events.0" in n and "after the end" in n for n in sc.timeline.notes)
    assert any("leader.schedule.0" in n and "after the end" in n for n in sc.timeline.notes)
    r = simulate(sc)
    for name in RESULT_ARRAYS:
        assert np.array_equal(getattr(r0, name), getattr(r, name)), name


def test_the_run_before_the_first_change_is_the_unchanged_run(plain):
    _, r0 = plain
    d = paper(schedule=[{"t": 15.7, "v": 0.4, "omega": -0.2}], events=[{"t": 20.0, "pin": 1, "weight": 0.0}])
    r = simulate(scenario_from_dict(d))
    k = 157
    for name in ("poses", "leader"):            # states up to and including t_k (the change acts from t_k on)
        assert np.array_equal(getattr(r, name)[:k + 1], getattr(r0, name)[:k + 1]), name
    for name in ("e1", "e2", "z", "zL"):        # the sample at t_k already shows the new phase's errors
        assert np.array_equal(getattr(r, name)[:k], getattr(r0, name)[:k]), name
    for name in ("v", "omega"):
        assert np.array_equal(getattr(r, name)[:k], getattr(r0, name)[:k]), name
    assert not np.allclose(r.leader[k + 5], r0.leader[k + 5])


# ---------------------------------------------------------------- the leader's path

def arcs(pose, pieces, T):
    """The leader's poses every T from pose over pieces [(duration s, v, omega)]: circles and lines in
    closed form (centre and radius v/omega), independent of the engine's sinc formula."""
    x, y, th = map(float, pose)
    out = [(x, y, th)]
    for dur, v, w in pieces:
        for t in T * np.arange(1, int(round(dur / T)) + 1):
            if w == 0:
                p = (x + v * t * np.cos(th), y + v * t * np.sin(th), th)
            else:
                rad = v / w
                cx, cy = x - rad * np.sin(th), y + rad * np.cos(th)
                p = (cx + rad * np.sin(th + w * t), cy - rad * np.cos(th + w * t), th + w * t)
            out.append(p)
        x, y, th = out[-1]
    return np.array(out)


def test_leader_follows_the_schedule_as_exact_arcs():
    sched = [{"t": 5.04, "v": 0.5, "omega": -0.3}, {"t": 10.0, "v": 0.3, "omega": 0.0},
             {"t": 15.0, "v": 0.4, "omega": 0.25}]
    sc = scenario_from_dict(paper(duration=20.0, schedule=sched))
    assert any("leader.schedule.0" in n and "rounded to 5 s" in n for n in sc.timeline.notes)
    ref = arcs(sc.leader_pose, [(5.0, 0.4, 0.2), (5.0, 0.5, -0.3), (5.0, 0.3, 0.0), (5.0, 0.4, 0.25)], 0.1)
    r = simulate(sc)
    np.testing.assert_allclose(r.leader, ref, atol=1e-9)
    np.testing.assert_allclose(sc.leader_path(), ref, atol=1e-9)          # the obstacle warning's path
    rows = list(csv.DictReader(io.StringIO(trajectory_csv(r))))
    lead = [(float(x["t"]), float(x["v"]), float(x["omega"])) for x in rows if x["robot"] == "L" and x["v"]]
    assert lead[49][1:] == (0.4, 0.2) and lead[50][1:] == (0.5, -0.3) and lead[120][1:] == (0.3, 0.0)


# ---------------------------------------------------------------- the sign switch

def test_sign_switch_recomputes_z2_with_the_new_sign_and_zero_omega_keeps_it():
    sched = [{"t": 10.0, "v": 0.4, "omega": -0.2}, {"t": 15.0, "v": 0.4, "omega": 0.0}]
    sc = scenario_from_dict(paper(duration=20.0, schedule=sched))
    r = simulate(sc)
    F, off, a = sc.F, sc.offsets, sc.alpha

    def errors(k, s):
        z = transform(r.poses[k], off, a, s)
        zL = transform(r.leader[k], np.zeros(2), a, s)
        return F @ (z - zL)
    k = 100
    old, new = errors(k, 1.0), errors(k, -1.0)
    np.testing.assert_allclose(r.e2[k], new[:, 1:], atol=1e-12)           # recorded with the new sign
    np.testing.assert_allclose(r.e2[k - 1], errors(k - 1, 1.0)[:, 1:], atol=1e-12)
    np.testing.assert_allclose(new[:, 1] - old[:, 1], -2 * a * old[:, 2], atol=1e-12)   # z2 jumps by 2 alpha e_z3
    np.testing.assert_array_equal(new[:, [0, 2]], old[:, [0, 2]])        # e1 and z3 errors do not jump
    # through omega_L = 0 the sign in force is kept: the sample at 15 s uses s = -1, and nothing jumps
    np.testing.assert_allclose(r.e2[150], errors(150, -1.0)[:, 1:], atol=1e-12)
    assert [p["sign"] for p in phase_analysis(sc)] == [1.0, -1.0, -1.0]


# ---------------------------------------------------------------- events

def test_same_time_events_apply_in_the_order_given():
    ev = [{"t": 1.0, "pin": 1, "weight": 0.0}, {"t": 1.0, "pin": 1, "weight": 2.0}]
    for order, b in ((ev, 2.0), (ev[::-1], 0.0)):
        sc = scenario_from_dict(paper(duration=3.0, events=order))
        ph = sc.timeline.at_step(sc, 10)
        assert ph.B[0] == b and sc.timeline.at_step(sc, 9).B[0] == 1.0
        np.testing.assert_array_equal(ph.F, np.diag(ph.A.sum(axis=1)) - ph.A + np.diag(ph.B))


def test_failed_robot_stands_still_in_trajectory_csv_and_its_receivers_lose_it():
    sc = scenario_from_dict(preset("tree-failure", duration=25.0))
    r = simulate(sc)
    rows = list(csv.DictReader(io.StringIO(trajectory_csv(r))))
    r2 = [x for x in rows if x["robot"] == "R2"]
    assert len(r2) == len(r.t)                                            # it stays in the record
    after = [x for x in r2 if float(x["t"]) >= 20.0 - 1e-9]
    assert len(after) == 51
    assert {(x["x"], x["y"], x["theta"]) for x in after} == {(after[0]["x"], after[0]["y"], after[0]["theta"])}
    assert all(float(x["v"]) == 0.0 and float(x["omega"]) == 0.0 for x in after[:-1])
    assert float(r2[199]["v"]) != 0.0                                     # it moved before
    ph = r.scenario                                                       # the last phase
    assert ph.failed.tolist() == [False, True, False, False, False]
    assert not ph.A[:, 1].any() and not ph.A[1].any() and ph.B[1] == 0
    np.testing.assert_array_equal(r.e1[200:, 1], 0.0)                     # out of the consensus


def test_formation_event_switches_the_slots():
    sc = scenario_from_dict(preset("wedge-to-line", duration=32.0))
    r = simulate(sc)
    line = np.array(sc.preset.events[0].formation)
    np.testing.assert_array_equal(r.scenario.offsets, line)
    s = summarize(r)
    assert s["final"]["shape_error"] > 0.05              # measured against the line, 2 s after the switch


# ---------------------------------------------------------------- phases against the analysis

def test_lost_pin_phases_match_the_analysis_of_each_graph():
    d = preset("lost-pin", duration=40.0)
    sc = scenario_from_dict(d)
    r = simulate(sc)
    s = summarize(r, analyze(sc))
    ph = s["phases"]
    assert [(p["start"], p["end"]) for p in ph] == [(0.0, 20.0), (20.0, 30.0), (30.0, 40.0)]
    assert [p["spanning_tree"] for p in ph] == [True, False, True]
    assert s["time_without_spanning_tree"] == pytest.approx(10.0, abs=1e-9)
    unpinned = json.loads(json.dumps(d))
    unpinned["graph"]["B"][0] = 0.0
    an0, an1 = analyze(scenario_from_dict(d)), analyze(scenario_from_dict(unpinned))   # independent scenarios
    assert ph[1]["unreachable_followers"] == an1.unreachable == [1, 2, 3, 4, 5]
    for p, an in zip(ph, (an0, an1, an0), strict=True):
        assert p["heading_loop_spectral_radius"] == pytest.approx(an.heading_loop_spectral_radius, abs=1e-12)
        assert p["lateral_decay_rate"] == an.lateral_decay_rate
    # F singular: the consensus errors stay small while the group drifts away from the leader
    k0, k1 = 200, 300
    cen = np.hypot(*(r.poses[:, :, :2].mean(axis=1) - r.leader[:, :2] - sc.offsets.mean(axis=0)).T)
    assert ph[1]["peak_error"] < 0.05 and cen[k1 - 1] > 10 * cen[k0]
    assert ph[2]["peak_error"] > 1.0                     # the pin returns: the drift shows as a jump


def test_tree_failure_phase_loses_the_subtree():
    d = preset("tree-failure")
    sc = scenario_from_dict(d)
    p0, p1 = phase_analysis(sc)
    A = np.array(sc.A)
    A[:, 1] = 0.0
    A[1, :] = 0.0
    assert p1["unreachable_followers"] == [i for i in unreachable_followers(A, sc.B) if i != 2] == [4, 5]
    assert p1["failed_followers"] == [2] and p0["spanning_tree"] and not p1["spanning_tree"]


def test_lateral_errors_decay_at_the_predicted_rate_after_a_formation_switch():
    sc = scenario_from_dict(preset("wedge-to-line", duration=45.0))
    r = simulate(sc)
    s = summarize(r)
    p = s["phases"][1]
    ez3 = np.abs(r.e2[:, :, 1]).max(axis=1)
    rate = np.log(ez3[320] / ez3[420]) / (r.t[420] - r.t[320])
    assert rate == pytest.approx(p["lateral_decay_rate"], rel=0.1)         # alpha |omega_L| = 0.2 1/s
    assert p["peak_error"] > 0.1 and p["settling_time"] is not None and 5 < p["settling_time"] < 15


# ---------------------------------------------------------------- validation

BAD = [
    ({"events": [{"t": 1.0, "pin": 1}]}, "events.0: weight: a 'pin' event needs the new weight"),
    ({"events": [{"t": 1.0, "pin": 1, "fail": 2, "weight": 1}]}, "events.0: give exactly one of"),
    ({"events": [{"t": 1.0, "fail": 2, "weight": 1.0}]}, "events.0: weight: a 'fail' event takes no weight"),
    ({"events": [{"t": 1.0, "pin": 6, "weight": 1.0}]}, "events.0.pin: followers are numbered 1..5, got 6"),
    ({"events": [{"t": 1.0, "fail": 0}]}, "events.0.fail: followers are numbered 1..5, got 0"),
    ({"events": [{"t": 1.0, "edge": [2, 2], "weight": 1.0}]}, "events.0.edge: an edge from a follower to itself"),
    ({"events": [{"t": 1.0, "edge": [1, 9], "weight": 1.0}]}, "events.0.edge: followers are numbered 1..5"),
    ({"events": [{"t": 1.0, "edge": [1, 2, 3], "weight": 1.0}]}, "events.0: edge: expected [j, i]"),
    ({"events": [{"t": 1.0, "edge": [1, 2], "weight": -1.0}]}, "events.0: weight: -1 is negative"),
    ({"events": [{"t": 1.0, "formation": [[0, 0]]}]}, "events.0.formation: has 1 slots, expected 5"),
    ({"events": [{"t": -1.0, "fail": 1}]}, "events.0.t: Input should be greater than or equal to 0"),
    ({"events": [{"t": 1.0, "explode": 1}]}, "events.0.explode: unknown key"),
    ({"schedule": [{"t": 5.0, "v": 1, "omega": 0}, {"t": 5.0, "v": 1, "omega": 1}]},
     "leader.schedule.1.t: 5 s is not after the previous entry's 5 s"),
    ({"schedule": [{"t": 5.0, "v": 1}]}, "leader.schedule.0.omega: Field required"),
]


@pytest.mark.parametrize(("change", "message"), BAD, ids=[m[:40] for _, m in BAD])
def test_bad_timelines_are_refused_naming_the_field(change, message):
    d = paper(**change)
    with pytest.raises(PresetError) as e:
        parse_preset(d)
    assert any(message in ln for ln in e.value.errors), e.value.errors


def test_cli_check_notes_rounding_and_run_refuses_bad_events(tmp_path, capsys):
    good = tmp_path / "good.json"
    good.write_text(json.dumps(paper(events=[{"t": 10.04, "fail": 1}, {"t": 99.0, "pin": 1, "weight": 0.0}])))
    assert cli.main(["check", str(good)]) == 0
    out = capsys.readouterr().out
    assert "events.0: t = 10.04 s is not on the sampling grid (T = 0.1 s); it is rounded to 10 s" in out
    assert "events.1: t = 99 s is at or after the end of the run (30 s); it does nothing" in out
    assert "10 s: R1 fails. NO spanning tree (unreachable: R2, R3, R4, R5)" in out
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(paper(events=[{"t": 1.0, "fail": 7}])))
    out_dir = tmp_path / "out"
    assert cli.main(["run", str(bad), "--out", str(out_dir)]) == 2
    assert "events.0.fail: followers are numbered 1..5, got 7" in capsys.readouterr().err
    assert not out_dir.exists()


def test_cli_run_writes_and_prints_the_phases(tmp_path, capsys):
    out_dir = tmp_path / "out"
    assert cli.main(["run", str(PRESETS / "lost-pin.json"), "--duration", "25", "--out", str(out_dir)]) == 0
    text = capsys.readouterr().out
    assert "Phases (time without a spanning tree: 5 s):" in text
    assert "20 s-25 s: b_1 (leader pins R1) = 0. NO spanning tree" in text
    s = json.loads((out_dir / "summary.json").read_text())
    assert [p["start"] for p in s["phases"]] == [0.0, 20.0] and s["time_without_spanning_tree"] == 5.0
    api = simulate(scenario_from_dict(preset("lost-pin", duration=25.0)))          # the Python API, same run
    assert (out_dir / "trajectory.csv").read_text() == trajectory_csv(api)


def test_phases_of_a_windowed_record_use_the_samples_it_has():
    d = paper(duration=12.0, events=[{"t": 4.0, "pin": 1, "weight": 0.0}, {"t": 8.0, "pin": 1, "weight": 1.0}])
    sc = scenario_from_dict(d)
    full = Simulation(sc).run()
    win = Simulation(sc, history=50).run()                   # about the last 5 s
    pf, lost_f = summarize(full)["phases"], summarize(full)["time_without_spanning_tree"]
    pw, lost_w = summarize(win)["phases"], summarize(win)["time_without_spanning_tree"]
    assert lost_f == lost_w == pytest.approx(4.0)
    assert pw[0]["peak_error"] is None and pw[0]["end"] == pf[0]["end"] == 4.0
    assert pw[2] == pf[2]                                    # the last phase lies inside the window
    assert pw[1]["final_error"] == pf[1]["final_error"]
    from app.outputs.files import trajectory_table
    vals, _ = trajectory_table(win)
    np.testing.assert_array_equal(vals[:-1, 0, 5], full.scenario.omega_L)   # no schedule: constant
    sched = scenario_from_dict(paper(duration=12.0, schedule=[{"t": 9.0, "v": 0.4, "omega": -0.2}]))
    vals, _ = trajectory_table(Simulation(sched, history=50).run())       # a window of the last samples
    i = int(np.argmin(np.abs(vals[:, 0, 0] - 9.0)))
    assert vals[0, 0, 0] > 6.5 and vals[i - 1, 0, 5] == 0.2 and vals[i, 0, 5] == -0.2   # the switch at 9 s


def test_changes_at_t_0_hold_from_the_first_sample():
    line = [[0.0, 0.3 * i] for i in range(5)]
    d = paper(duration=2.0, schedule=[{"t": 0.0, "v": 0.3, "omega": -0.1}],
              events=[{"t": 0.0, "formation": line}, {"t": 0.0, "fail": 5}])
    sc = scenario_from_dict(d)
    sim = Simulation(sc)
    assert sim.scenario.sign == -1.0 and sim.scenario.omega_L == -0.1
    np.testing.assert_array_equal(sim.scenario.offsets, line)
    r = sim.run()
    np.testing.assert_allclose(r.leader, arcs(sc.leader_pose, [(2.0, 0.3, -0.1)], 0.1), atol=1e-9)
    np.testing.assert_array_equal(r.poses[:, 4], np.repeat(r.poses[:1, 4], len(r.t), axis=0))   # never moves
    z = transform(r.poses[0], np.array(line, float), sc.alpha, -1.0)
    zL = transform(r.leader[0], np.zeros(2), sc.alpha, -1.0)
    np.testing.assert_allclose(r.e2[0], (sim.scenario.F @ (z - zL))[:, 1:], atol=1e-12)
    assert phase_analysis(sc)[0]["changes"] == ["new formation", "R5 fails"]
