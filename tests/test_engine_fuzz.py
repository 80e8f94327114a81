"""Hypothesis runs of the engine on random VALID presets: core.simulate never raises, the summary is
produced, and non-finite or runaway states are reported as a divergence with a reason, not as a crash.
Also: two runs of the same preset give identical arrays."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st

import core
from core.analysis import analyze
from core.controller import Controller
from core.metrics import summarize
from core.simulate import Simulation

RESULT_ARRAYS = ("t", "poses", "leader", "z", "zL", "e1", "e2", "v", "omega", "rounds", "iterations",
                 "max_iterations", "residual", "plan_change", "relaxed", "unsolved", "relaxed_rows",
                 "dropped_rows", "failed")

FUZZ = settings(max_examples=20, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SCHEMES = ("hold", "exchange", "drop")


def decades(lo: float, hi: float):
    """Log-uniform over [10**lo, 10**hi]."""
    return st.floats(lo, hi).map(lambda e: float(10.0 ** e))


@st.composite
def presets(draw, max_followers=8, scheme=None):
    M = draw(st.integers(1, max_followers))
    coord = st.floats(-3, 3)
    followers = [{"pose": [draw(coord), draw(coord), draw(st.floats(-math.pi, math.pi))],
                  "offset": [draw(st.floats(-1, 1)), draw(st.floats(-1, 1))]} for _ in range(M)]
    weight = st.one_of(st.just(1.0), decades(-2, 2))
    # random directed graph: each ordered pair is an edge with probability p (can lack a spanning tree)
    p = draw(st.sampled_from([0.0, 0.2, 0.5, 1.0]))
    A = [[0.0] * M for _ in range(M)]
    for i in range(M):
        for j in range(M):
            if i != j and draw(st.floats(0, 1)) < p:
                A[i][j] = draw(weight)
    B = [draw(weight) if draw(st.floats(0, 1)) < 0.4 else 0.0 for _ in range(M)]
    if draw(st.booleans()):
        graph = {"A": A, "B": B}
    else:
        graph = {"edges": [[j + 1, i + 1, A[i][j]] for i in range(M) for j in range(M) if A[i][j] > 0], "B": B}
    N = draw(st.integers(1, 5))
    Nu = draw(st.integers(1, N))
    T = draw(st.floats(0.02, 0.5))
    duration = max(T, draw(st.floats(0.5, 3.0)))
    v_max = draw(decades(-1, 1.5))
    limits = {"v_max": v_max, "omega_max": draw(decades(-1, 1)), "dv_max": draw(decades(-1.5, 1)),
              "domega_max": draw(decades(-1.5, 1)), "e_max": draw(decades(-0.5, 2))}
    if draw(st.booleans()):
        limits["v_min"] = draw(st.floats(-v_max, v_max * 0.9))
    return {
        "schema_version": 1,
        "name": "fuzz",
        "duration": duration,
        "leader": {"pose": [draw(coord), draw(coord), draw(st.floats(-math.pi, math.pi))],
                   "v": draw(st.floats(-1, 1)), "omega": draw(st.one_of(st.just(0.0), st.floats(-1, 1)))},
        "followers": followers,
        "graph": graph,
        "mpc": {"T": T, "N": N, "Nu": Nu, "Q": draw(decades(-2, 8)), "R": draw(decades(-2, 6)),
                "alpha": draw(decades(-1, 0.7))},
        "limits": limits,
        "coordination": {"scheme": scheme or draw(st.sampled_from(SCHEMES)),
                         "max_rounds": draw(st.integers(1, 50)), "tol": draw(decades(-10, -3))},
        "solver": {"method": "gpnn", "tol": draw(decades(-10, -4)), "max_iter": draw(st.sampled_from([500, 5000])),
                   "warm_start": draw(st.booleans())},
    }


def check_result(sc, result) -> dict:
    """The properties every run has, whatever the design: a summary, and divergence reported as such."""
    summary = summarize(result, analyze(sc))
    from app.outputs.files import summary_text
    json.loads(summary_text(summary))                   # complete, strict JSON (no NaN)
    states = np.concatenate([result.poses.ravel(), result.leader.ravel(), result.v.ravel(), result.omega.ravel()])
    nonfinite = not np.isfinite(states).all()
    # after a step (the initial placement is the user's, however far apart)
    runaway = np.isfinite(states).all() and result.steps > 0 and \
        float(np.abs(result.poses[1:] - result.leader[1:, None, :]).max()) > Simulation.RUNAWAY
    if nonfinite or runaway:
        assert summary["diverged"] is True and summary["diverged_reason"], summary
        assert result.stopped and "diverged" in result.stopped
        assert summary["converged"] is False
    if summary["diverged"]:
        assert isinstance(summary["diverged_reason"], str) and summary["diverged_reason"]
    else:
        assert not nonfinite and summary["diverged_reason"] is None
    if result.stopped is None:
        assert result.steps == sc.steps
    else:
        assert 0 <= result.steps <= sc.steps      # a breakdown in the first period leaves 0 steps
    assert result.poses.shape == (result.steps + 1, sc.M, 3) and result.v.shape == (result.steps, sc.M)
    return summary


@pytest.mark.parametrize("scheme", SCHEMES)
@FUZZ
@given(data=st.data())
def test_simulate_never_raises_on_valid_presets(scheme, data):
    d = data.draw(presets(scheme=scheme))
    sc = core.scenario_from_dict(d)                     # valid by construction: parsing must accept it
    result = core.simulate(sc)
    s = check_result(sc, result)
    event(f"M={sc.M}")
    event(f"scheme={sc.scheme}")
    event("spanning tree" if s["spanning_tree"] else "no spanning tree")
    event("diverged" if s["diverged"] else ("converged" if s["converged"] else "not converged"))
    event(f"steps={min(sc.steps, 100) // 20 * 20}+")


@st.composite
def extreme_presets(draw):
    """Valid presets at the far ends of the schema: states, speeds and weights up to core.preset.BIG,
    Q and R down to their lower bound, alpha up to 100, limits up to 1e6; a few steps, few solver iterations."""
    from core.preset import BIG
    d = draw(presets(max_followers=4))
    X = draw(st.sampled_from([1e2, 1e4, BIG]))
    W = draw(st.sampled_from([1.0, 1e3, BIG]))
    big = st.one_of(st.floats(-X, X), st.sampled_from([-X, X, 0.0]))
    for f in d["followers"]:
        f["pose"] = [draw(big) for _ in range(3)]
        f["offset"] = [draw(big) for _ in range(2)]
    d["leader"] = {"pose": [draw(big) for _ in range(3)], "v": draw(big), "omega": draw(big)}
    g = d["graph"]
    g["B"] = [min(BIG, b * W) for b in g["B"]]
    if "A" in g:
        g["A"] = [[min(BIG, a * W) for a in row] for row in g["A"]]
    else:
        g["edges"] = [[e[0], e[1], min(BIG, e[2] * W)] for e in g["edges"]]
    d["mpc"].update(Q=draw(decades(-9, 12)), R=draw(decades(-9, 12)), alpha=draw(decades(-9, 2)))
    if draw(st.booleans()):
        d["limits"] = {k: 1e6 for k in ("v_max", "omega_max", "dv_max", "domega_max", "e_max")}
    d["duration"] = max(d["mpc"]["T"], 0.5)
    d["solver"]["max_iter"] = 200
    return d


@settings(max_examples=25, deadline=None, derandomize=True, database=None, phases=[Phase.generate],
          report_multiple_bugs=False, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(extreme_presets())
def test_extreme_valid_presets_diverge_cleanly(d):
    """At the schema's bounds the engine may blow up numerically; that is a divergence, not an exception."""
    sc = core.scenario_from_dict(d)
    with np.errstate(all="ignore"):
        check_result(sc, core.simulate(sc))


def _tiny(**changes):
    """Three followers at the origin, all pinned, no edges; half a second."""
    d = {"schema_version": 1, "name": "breakdown", "duration": 0.5,
         "leader": {"pose": [0.0, 0.0, 0.0], "v": 0.0, "omega": 0.0},
         "followers": [{"pose": [0.0, 0.0, 0.0], "offset": [0.0, 0.0]} for _ in range(3)],
         "graph": {"edges": [], "B": [1.0, 1.0, 1.0]},
         "mpc": {"T": 0.5, "N": 4, "Nu": 3, "Q": 1e8, "R": 1.0, "alpha": 10.0},
         "limits": {k: 1.0 for k in ("v_max", "omega_max", "dv_max", "domega_max", "e_max")},
         "coordination": {"scheme": "hold", "max_rounds": 1, "tol": 1e-3},
         "solver": {"method": "gpnn", "tol": 1e-4, "max_iter": 200, "warm_start": False}}
    for k, v in changes.items():
        if isinstance(v, dict):
            d[k].update(v)
        else:
            d[k] = v
    return d


# Shrunk examples found by test_extreme_valid_presets_diverge_cleanly (valid presets, absurd designs).
BREAKDOWNS = {
    "leader-omega-2623-eigvals": _tiny(leader={"omega": 2623.0}),
    "leader-omega-2623-alpha-100-singular": _tiny(leader={"omega": 2623.0}, mpc={"Q": 1e7, "alpha": 100.0}),
}


# What each does now: runs to its end and diverges beyond e_max with its failed QPs counted (the two
# 2623 rad/s cases broke the linear algebra while an unsolved heading QP's diverged dual became omega;
# since the infeasibility policy its QP is re-solved without error rows, stays unsolved within
# max_iter = 200 and is reported as failed).
@pytest.mark.parametrize("name", sorted(BREAKDOWNS))
def test_absurd_designs_diverge_with_their_failed_qps_counted(name):
    """Absurd designs that once broke the linear algebra end as a counted divergence, not a crash."""
    sc = core.scenario_from_dict(BREAKDOWNS[name])
    with np.errstate(all="ignore"):
        r = core.simulate(sc)
    s = check_result(sc, r)
    assert s["diverged"] and not s["converged"]
    assert r.stopped is None and r.steps == sc.steps and "exceeded e_max" in s["diverged_reason"]
    assert s["solver"]["deviations"]["failed_qps"][0] == sc.M == r.failed[0, 0]


def test_numerical_breakdown_stops_the_run_as_a_divergence(monkeypatch):
    """A step whose linear algebra raises stops the run with the reason named (Simulation.step): forced
    here, since whether a design breaks the linear algebra depends on the platform's rounding."""
    sc = core.scenario_from_dict(_tiny())

    def broken(*args, **kwargs):
        raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    monkeypatch.setattr(Controller, "step", broken)
    r = core.simulate(sc)
    s = check_result(sc, r)
    assert r.steps == 0 and r.stopped.startswith("numerical breakdown at t = 0.00 s (LinAlgError")
    assert s["diverged"] and not s["converged"] and r.stopped in s["diverged_reason"]


@pytest.mark.parametrize("turns", [1, -3, 159154])
def test_a_start_heading_is_an_angle(turns):
    """A follower's start heading of theta + 2 pi n is the angle theta (core.model.start_headings): the run
    is the one from theta, every array of it, whatever n (999996 rad, n = 159154, once broke the linear
    algebra on some platforms and not on others). The robot turns the short way and the formation
    converges."""
    theta = 999996.0 - 2 * np.pi * 159154
    assert -np.pi < theta < np.pi
    near = _tiny(mpc={"T": 0.25, "Q": 1e4}, duration=2.0,
                 limits={k: 1e6 for k in ("v_max", "omega_max", "dv_max", "domega_max", "e_max")})
    near["followers"][2]["pose"] = [0.0, 0.0, theta]
    far = json.loads(json.dumps(near))
    far["followers"][2]["pose"][2] = theta + 2 * np.pi * turns
    runs = []
    for d in (near, far):
        sc = core.scenario_from_dict(d)
        r = core.simulate(sc)
        runs.append((r, check_result(sc, r)))
    (a, sa), (b, sb) = runs
    assert b.stopped is None and b.steps == a.steps
    for name in ("t", "v", "omega", "e1", "e2", "leader"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(b.poses, a.poses, rtol=0, atol=1e-9)
    assert np.abs(b.omega).max() < 2 * np.pi / 0.25      # no spinning through the extra turns
    assert sb["converged"] and sa["converged"] and not sb["diverged"]


@settings(max_examples=12, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(presets(max_followers=5))
def test_repeatable(d):
    sc = core.scenario_from_dict(d)
    a, b = core.simulate(sc), core.simulate(core.scenario_from_dict(json.loads(json.dumps(d))))
    for name in RESULT_ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True), name
    assert a.stopped == b.stopped


# ---------------------------------------------------------------- divergence is reported, not raised

def _paper(**changes):
    d = json.loads((Path(__file__).resolve().parents[1] / "presets" / "paper-section-vi.json")
                   .read_text(encoding="utf-8"))
    d["duration"] = 2.0
    for k, v in changes.items():
        d[k] = {**d[k], **v} if isinstance(v, dict) else v
    return core.scenario_from_dict(d)


def test_nonfinite_inputs_are_a_divergence(monkeypatch):
    """A controller that produces NaN (numerical breakdown) stops the run as diverged, with a reason."""
    from core import controller as ctl
    real = ctl.Controller.step
    calls = {"n": 0}

    def step(self, *a, **k):
        v, w, info = real(self, *a, **k)
        calls["n"] += 1
        if calls["n"] >= 3:
            v = np.full_like(v, np.nan)
        return v, w, info
    monkeypatch.setattr(ctl.Controller, "step", step)
    sc = _paper()
    r = core.simulate(sc)
    assert r.steps == 3 and r.stopped and "non-finite" in r.stopped
    s = check_result(sc, r)
    assert s["diverged"] and "non-finite" in s["diverged_reason"]


def test_runaway_is_a_divergence(monkeypatch):
    from core import controller as ctl
    real = ctl.Controller.step

    def step(self, *a, **k):
        v, w, info = real(self, *a, **k)
        return np.full_like(v, 1e8), w, info
    monkeypatch.setattr(ctl.Controller, "step", step)
    sc = _paper()
    r = core.simulate(sc)
    assert r.steps == 1 and "ran away" in r.stopped
    s = check_result(sc, r)
    assert s["diverged"] and "ran away" in s["diverged_reason"]


def test_unstable_design_is_reported_as_diverged():
    """A real design that runs away (a fast leader the followers cannot follow), without any patching."""
    sc = _paper(leader={"v": 1e6}, solver={"max_iter": 2000})
    r = core.simulate(sc)
    s = check_result(sc, r)
    assert r.stopped and "ran away" in r.stopped and 0 < r.steps < sc.steps
    assert s["diverged"] and r.stopped in s["diverged_reason"]


@pytest.mark.parametrize("changes", [
    {"graph": {"A": [[0] * 5 for _ in range(5)], "B": [0] * 5}},       # nobody hears the leader
    {"mpc": {"R": 1e12}},                                              # frozen inputs: errors grow
    {"limits": {"e_max": 0.01}},                                       # errors beyond e_max at once
])
def test_bad_designs_give_a_summary(changes):
    sc = _paper(**changes)
    s = check_result(sc, core.simulate(sc))
    assert s["converged"] is False
