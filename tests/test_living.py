"""Statistics of the living and followers cut off from the leader (issue 22; core.living, core.cutoff):
the final figures count the followers alive at the end, recomputed here from trajectory.csv alone; a
failure is an event with its time, not a limit violation; a follower that loses every path to the leader
stops within its limits and holds, and a run with one is never reported as settled."""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest

from app.outputs.files import trajectory_csv
from core.cutoff import CutOff, brake, reached
from core.living import cut_off_status
from core.metrics import summarize
from core.scenario import load_preset
from core.simulate import Simulation

PRESETS = Path(__file__).resolve().parents[1] / "presets"


def _table(result):
    """trajectory.csv parsed back: {robot: {column: (K+1,) floats}} (empty cells NaN)."""
    rows = list(csv.DictReader(io.StringIO(trajectory_csv(result))))
    out: dict[str, dict[str, list[float]]] = {}
    for r in rows:
        d = out.setdefault(r["robot"], {})
        for k, v in r.items():
            if k != "robot":
                d.setdefault(k, []).append(float(v) if v != "" else math.nan)
    return {name: {k: np.array(v) for k, v in cols.items()} for name, cols in out.items()}


def _final_from_csv(tab, live, offsets):
    """The final figures of the followers `live` (1-based) recomputed by hand from the table's last row."""
    L = {k: tab["L"][k][-1] for k in ("x", "y", "theta")}
    x = np.array([tab[f"R{i}"]["x"][-1] for i in live])
    y = np.array([tab[f"R{i}"]["y"][-1] for i in live])
    th = np.array([tab[f"R{i}"]["theta"][-1] for i in live])
    off = offsets[np.array(live) - 1]
    dx, dy = x - off[:, 0], y - off[:, 1]
    shape = max(dx.max() - dx.min(), dy.max() - dy.min())
    cx, cy = x.mean() - L["x"] - off[:, 0].mean(), y.mean() - L["y"] - off[:, 1].mean()
    dth = th - L["theta"]
    heading = max(abs(math.remainder(d, 2 * math.pi)) for d in dth)
    e1 = max(abs(tab[f"R{i}"]["e1"][-1]) for i in live)
    e2 = max(max(abs(tab[f"R{i}"]["e2_z2"][-1]), abs(tab[f"R{i}"]["e2_z3"][-1])) for i in live)
    return {"e1_max": e1, "e2_max": e2, "shape_error": shape, "centroid_error": math.hypot(cx, cy),
            "heading_error": heading}


@pytest.fixture(scope="module")
def paper40():
    return load_preset(PRESETS / "paper-section-vi.json").with_preset_changes(duration=40.0)


def test_a_leafs_failure_leaves_the_run_converged_with_the_live_robots_figures(paper40):
    sc = paper40.with_preset_changes(events=[{"t": 10.0, "fail": 5}])      # R5: nobody hears it
    res = Simulation(sc).run()
    s = summarize(res)
    tab = _table(res)
    want = _final_from_csv(tab, [1, 2, 3, 4], sc.offsets)
    for k, v in want.items():
        assert s["final"][k] == pytest.approx(v, abs=1e-9), k
    # R5's frozen pose would spoil them: the figures over all five are far off
    every = _final_from_csv(tab, [1, 2, 3, 4, 5], sc.offsets)
    assert every["shape_error"] > 0.1 and s["final"]["shape_error"] < 1e-2
    assert s["converged"] is True and s["diverged"] is False
    assert s["failed"] == [{"follower": 5, "t": 10.0}]
    assert "cut_off" not in s
    # the stop is an event: its u2 jump exceeds dv_max in the record, yet no violation is counted
    v, w, z3 = tab["R5"]["v"][:-1], tab["R5"]["omega"][:-1], res.z[:-1, 4, 2]
    u2 = v - (1 + sc.alpha ** 2) * w * z3
    assert np.abs(np.diff(u2)).max() > sc.dv_max
    assert s["violations"] == 0 and s["settling_time"]["1e-2"] is not None
    # the four others run as without the failure (to the GPNN's tolerance: R5's QP shares their batch)
    ref = Simulation(paper40).run()
    np.testing.assert_allclose(res.poses[:, :4], ref.poses[:, :4], rtol=0, atol=1e-8)
    assert summarize(ref)["final"]["e2_max"] == pytest.approx(s["final"]["e2_max"], rel=1e-6)


def test_a_pinned_followers_failure_cuts_the_others_off_and_they_stop(paper40):
    sc = paper40.with_preset_changes(events=[{"t": 10.0, "fail": 1}])      # R1: the only pinned follower
    res = Simulation(sc).run()
    s = summarize(res)
    tab = _table(res)
    want = _final_from_csv(tab, [2, 3, 4, 5], sc.offsets)
    for k, v in want.items():
        assert s["final"][k] == pytest.approx(v, abs=1e-9), k
    assert s["failed"] == [{"follower": 1, "t": 10.0}]
    assert s["cut_off"]["followers"] == [2, 3, 4, 5] and s["cut_off"]["since"] == [10.0] * 4
    assert s["cut_off"]["text"] == "R2, R3, R4, R5 cut off from the leader since 10.0 s"
    assert s["converged"] is False and s["settling_time"] == {"1e-2": None, "1e-3": None}
    _check_stop(sc, res, tab, [2, 3, 4, 5], k_cut=100)


def _check_stop(sc, res, tab, robots, k_cut):
    """Followers `robots` (1-based) cut off from period k_cut on: they slow down within dv_max (u2) and
    domega_max per period, come to rest and stay where they stopped (rows of trajectory.csv)."""
    k2 = 1 + sc.alpha ** 2
    for i in robots:
        v, w = tab[f"R{i}"]["v"][:-1], tab[f"R{i}"]["omega"][:-1]
        np.testing.assert_allclose(v, res.v[:, i - 1], rtol=1e-9, atol=1e-12)    # the file's rows are the run's
        v, w = res.v[:, i - 1], res.omega[:, i - 1]                               # full precision for the limits
        u2 = v - k2 * w * res.z[:-1, i - 1, 2]
        assert np.abs(np.diff(u2[k_cut - 1:])).max() <= sc.dv_max + 1e-12
        assert np.abs(np.diff(w[k_cut - 1:])).max() <= sc.domega_max + 1e-12
        rest = np.flatnonzero((v == 0) & (w == 0))
        assert len(rest) and rest[0] <= k_cut + 10, f"R{i} does not stop"
        k0 = rest[0]
        assert (v[k0:] == 0).all() and (w[k0:] == 0).all()
        x, y = tab[f"R{i}"]["x"], tab[f"R{i}"]["y"]
        assert np.ptp(x[k0 + 1:]) == 0 and np.ptp(y[k0 + 1:]) == 0
        assert np.abs(v).max() <= sc.v_max + 1e-12


def test_the_tree_failure_subtree_stops_instead_of_running_away():
    sc = load_preset(PRESETS / "tree-failure.json")
    res = Simulation(sc).run()
    s = summarize(res)
    tab = _table(res)
    _check_stop(sc, res, tab, [4, 5], k_cut=200)
    assert np.abs(res.v[200:, 3:5]).max() < 0.5            # they drove at v_min = -10 m/s before
    assert s["cut_off"]["text"] == "R4, R5 cut off from the leader since 20.0 s"
    assert s["failed"] == [{"follower": 2, "t": 20.0}]
    assert s["converged"] is False
    assert s["settling_time"] == {"1e-2": None, "1e-3": None}      # their errors read ~0: not settled
    assert s["final"]["e2_max"] < 1e-3                               # ... although every error is small
    second = s["phases"][1]
    assert second["start"] == 20.0 and second["settling_time"] is None
    # R1 and R3 (still pinned through R1) keep the formation
    np.testing.assert_array_equal(res.cut_off[:200], False)
    assert not res.cut_off[:, [0, 2]].any()


# ---------------------------------------------------------------- the pieces, by hand

def test_reached_follows_link_direction():
    M = 3                                  # L -> R1 -> R2, R3 -> R2 ; R3 hears nobody
    src, dst = np.array([3, 0, 2]), np.array([0, 1, 1])
    np.testing.assert_array_equal(reached(src, dst, np.ones(3, bool), M), [True, True, False])
    np.testing.assert_array_equal(reached(src, dst, np.array([True, False, True]), M), [True, False, False])
    # the reversed link R2 -> R3 would not reach R3 either way round
    np.testing.assert_array_equal(reached(np.array([3, 1]), np.array([0, 2]), np.ones(2, bool), M),
                                  [True, False, False])


def test_brake_moves_towards_rest_by_the_limits():
    u2, w = brake(np.array([3.0, -0.5, 0.1]), np.array([2.5, -0.3, 0.0]), np.array([0.2, 1.0, -4.0]),
                  alpha=1.0, dv_max=2.0, domega_max=1.0)
    np.testing.assert_allclose(w, [1.5, 0.0, 0.0])
    # targets -(1 + 1) * omega * z3 = [-0.6, 0, 0]; steps of at most 2 towards them
    np.testing.assert_allclose(u2, [1.0, 0.0, 0.0])


def test_cutoff_needs_a_path_once_had_and_excludes_the_failed():
    c = CutOff(3)
    np.testing.assert_array_equal(c.update(np.array([True, False, True]), None), [False, False, False])
    np.testing.assert_array_equal(c.update(np.array([False, False, True]), None), [True, False, False])
    np.testing.assert_array_equal(c.update(np.array([False, False, False]), np.array([False, False, True])),
                                  [True, False, False])
    np.testing.assert_array_equal(c.update(np.array([True, True, True]), None), [False, False, False])


def test_cut_off_status_names_the_last_spell():
    t = np.arange(6) * 0.5
    cut = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [1, 1]], bool)
    st = cut_off_status(t, cut)
    assert st["followers"] == [1, 2] and st["since"] == [1.5, 1.0] and st["steps"] == 4
    assert st["text"] == "R1 cut off from the leader since 1.5 s; R2 cut off from the leader since 1.0 s"
    assert cut_off_status(t, np.zeros((5, 2), bool)) is None
    assert cut_off_status(t, cut[:3])["text"].startswith("R2 cut off")


def test_a_live_simulation_reports_its_cut_off_followers():
    sc = load_preset(PRESETS / "tree-failure.json").with_preset_changes(duration=22.0)
    sim = Simulation(sc, history=50)
    while sim.k < 200:
        sim.step()
    assert sim.cut_off_status() is None
    sim.step()
    assert sim.cut_off_status()["text"] == "R4, R5 cut off from the leader since 20.0 s"
    while not sim.done:
        sim.step()
    assert sim.cut_off_status()["text"] == "R4, R5 cut off from the leader since 20.0 s"
