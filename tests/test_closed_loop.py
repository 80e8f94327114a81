"""The closed loop on the paper's case against the figures measured in NOTES.md ('What a correct
implementation shows', Section VI, 30 s), and the solvers and backends against each other."""
import numpy as np
import pytest

import core
from core.analysis import analyze
from core.controller import Controller
from core.metrics import summarize


def _summary(sc, backend="auto"):
    sim = core.Simulation(sc)
    sim.controller = Controller(sc, backend=backend)
    r = sim.run()
    return r, summarize(r, analyze(sc))


def test_paper_exchange_converges_as_published(paper_run, paper):
    """NOTES: exchange, Q = 1e4, R = 10 converges; shape error 1.9e-3 m; all errors < 1e-2 from 18.3 s;
    max |v| 3.25 m/s; about 5 and 70 rounds per step."""
    s = summarize(paper_run, analyze(paper))
    assert s["converged"] and not s["diverged"]
    assert s["final"]["shape_error"] < 5e-3
    assert abs(s["final"]["shape_error"] - 1.9e-3) < 0.2e-3
    assert 17.5 <= s["settling_time"]["1e-2"] <= 19.0
    assert s["violations"] == 0
    assert abs(s["max"]["v"] - 3.25) < 0.05
    r1, r2 = s["solver"]["rounds_per_step"]
    assert 4 <= r1 <= 6 and 60 <= r2 <= 80
    assert s["solver"]["unsolved_qps"] == 0 and s["solver"]["max_residual"] <= 1e-10


def test_hold_diverges_and_r1000_converges(paper):
    """NOTES: hold with R = 10 diverges (spectral radius 1.65, |v| far above v_max); hold with R = 1000
    converges with shape error 2.3e-3 m, settled at 18.7 s."""
    hold = paper.with_preset_changes(coordination={"scheme": "hold"})
    _, s = _summary(hold)
    assert s["diverged"] and not s["converged"]
    assert s["max"]["v"] > 20 and s["final"]["shape_error"] > 1.0
    assert abs(s["analysis"]["heading_loop_spectral_radius"] - 1.65) < 0.01
    _, s = _summary(hold.with_preset_changes(mpc={"R": 1000.0}))
    assert s["converged"]
    assert abs(s["final"]["shape_error"] - 2.3e-3) < 0.2e-3
    assert 18.0 <= s["settling_time"]["1e-2"] <= 19.5
    assert s["analysis"]["heading_loop_spectral_radius"] < 1


def test_drop_is_biased(paper):
    """NOTES: drop is stable but biased, shape error 0.12 m."""
    _, s = _summary(paper.with_preset_changes(coordination={"scheme": "drop"}))
    assert not s["diverged"] and not s["converged"]
    assert abs(s["final"]["shape_error"] - 0.12) < 0.01


def test_hold_stability_threshold_near_R134(paper):
    """NOTES: hold is stable for R > 134 on this case."""
    hold = paper.with_preset_changes(coordination={"scheme": "hold"})
    assert analyze(hold.with_preset_changes(mpc={"R": 125.0})).heading_loop_spectral_radius > 1
    assert analyze(hold.with_preset_changes(mpc={"R": 145.0})).heading_loop_spectral_radius < 1


def test_gpnn_and_exact_closed_loops_agree(paper_run, paper):
    exact = core.simulate(paper.with_preset_changes(solver={"method": "exact"}))
    assert np.abs(exact.poses - paper_run.poses).max() < 1e-6
    assert np.abs(exact.v - paper_run.v).max() < 1e-6


@pytest.mark.parametrize("scheme", ["exchange", "hold"])
def test_compiled_kernel_matches_numpy_reference(paper, scheme):
    sc = paper.with_preset_changes(coordination={"scheme": scheme}, duration=8.0)
    a, _ = _summary(sc, "numba")
    b, _ = _summary(sc, "numpy")
    assert np.abs(a.poses - b.poses).max() < 1e-8
    assert np.abs(a.iterations - b.iterations).max() <= 0.01 * np.abs(b.iterations).max() + 10


def test_run_repeats_exactly(paper):
    sc = paper.with_preset_changes(duration=5.0)
    a, b = core.simulate(sc), core.simulate(sc)
    for name in ("poses", "v", "omega", "e1", "e2", "iterations", "rounds"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_straight_leader_never_forms_laterally(paper):
    """omega_L = 0 (Assumption 1 violated): z3 errors are not controllable and never change when the
    robots start aligned with the leader."""
    sc = paper.with_preset_changes(leader={"pose": [3.5, 2.2, 0.0], "v": 0.4, "omega": 0.0}, duration=10.0)
    a = analyze(sc)
    assert a.lateral_decay_rate == 0
    r = core.simulate(sc)
    assert np.abs(r.e2[-1, :, 1] - r.e2[0, :, 1]).max() < 1e-9
    assert np.abs(r.e2[0, :, 1]).max() > 0.1


def test_no_spanning_tree_is_reported_not_crashed(paper):
    data = paper.preset.model_dump(mode="json", exclude_none=True)
    data["graph"]["B"] = [0, 0, 0, 0, 0]
    data["graph"]["B"][1] = 1           # pin R2: R2 reaches nobody who... (R1 listens to R3 only)
    data["duration"] = 3.0
    sc = core.scenario_from_dict(data)
    a = analyze(sc)
    assert not a.spanning_tree and a.unreachable
    r = core.simulate(sc)
    assert r.steps == 30 and np.isfinite(r.poses).all()


def test_bounded_history_keeps_the_last_window(paper):
    sc = paper.with_preset_changes(duration=6.0)
    full = core.simulate(sc)
    sim = core.Simulation(sc, history=20)
    win = sim.run()
    assert len(win.t) == 20 and len(win.v) == 19
    assert np.array_equal(win.poses, full.poses[-20:]) and np.array_equal(win.v, full.v[-19:])


def _shift(paper, dx, frame=None):
    d = paper.preset.model_dump(mode="json", exclude_none=True)
    for p in [d["leader"]] + d["followers"]:
        p["pose"][0] += dx
        p["pose"][1] += dx
    if frame:
        d["mpc"]["frame"] = frame
    return core.scenario_from_dict(d)


def test_world_frame_depends_on_the_origin_leader_frame_does_not(paper):
    """NOTES: the transform uses absolute coordinates, so the same scene shifted by (100, 100) m
    violates v_max; expressing poses relative to the leader's start removes this dependence."""
    far = summarize(core.simulate(_shift(paper, 100.0)))
    assert far["violations"] > 0 and far["max"]["v"] > paper.v_max
    a = core.simulate(_shift(paper, 0.0, "leader_start"))
    b = core.simulate(_shift(paper, 100.0, "leader_start"))
    assert np.abs(b.poses[:, :, :2] - 100.0 - a.poses[:, :, :2]).max() < 1e-8
    assert summarize(b)["converged"]
