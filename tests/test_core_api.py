"""The engine's public surface for views: the record (Ring, Simulation.history), the live-change rule
(reset_reason), the divergence rule and the schema's field specs."""
from __future__ import annotations

import numpy as np
import pytest

import core
from core import metrics
from core.fields import field_spec
from core.history import Ring
from core.simulate import RESET_FIELDS, Simulation, reset_reason


def test_ring_keeps_the_last_samples_in_order():
    r = Ring(4)
    assert r.view((2,)).shape == (0, 2)
    for k in range(3):
        r.append([k, -k])
    np.testing.assert_array_equal(r.view(), [[0, 0], [1, -1], [2, -2]])
    for k in range(3, 11):
        r.append([k, -k])
        assert len(r) == min(k + 1, 4)
        np.testing.assert_array_equal(r.view()[:, 0], np.arange(k - 3, k + 1))
    with pytest.raises(ValueError):
        r.view()[0, 0] = 5          # views are read-only


def test_growing_ring_drops_nothing():
    r = Ring(2, grow=True)
    for k in range(37):
        r.append(np.full((2, 3), k))
    v = r.view()
    assert v.shape == (37, 2, 3) and r.cap >= 37
    np.testing.assert_array_equal(v[:, 0, 0], np.arange(37))


def test_history_is_the_result(paper):
    sim = Simulation(paper)
    for _ in range(12):
        sim.step()
    res = sim.result()
    for name in ("t", "poses", "leader", "e1", "e2", "v", "omega", "rounds", "iterations"):
        np.testing.assert_array_equal(sim.history(name), getattr(res, name))
    e1, e2 = sim.errors
    np.testing.assert_array_equal(e1, res.e1[-1])
    np.testing.assert_array_equal(e2, res.e2[-1])
    v, w = sim.inputs
    np.testing.assert_array_equal(v, res.v[-1])
    np.testing.assert_array_equal(w, res.omega[-1])
    np.testing.assert_allclose(sim.history("shape"), metrics.shape_error(res.poses, paper.offsets))


def test_bounded_history_keeps_the_window(paper):
    sim = Simulation(paper, history=5)
    for _ in range(9):
        sim.step()
    res = sim.result()
    assert len(res.t) == 5 and len(res.v) == 4
    np.testing.assert_allclose(res.t, np.arange(5, 10) * paper.T)


def _changed(sc, path, value):
    top, _, leaf = path.partition(".")
    return sc.with_preset_changes(**({top: {leaf: value}} if leaf else {top: value}))


@pytest.mark.parametrize("path,value", [
    ("mpc.R", 1000.0), ("mpc.Q", 5.0), ("mpc.alpha", 2.0), ("limits.v_max", 3.0), ("leader.v", 0.5),
    ("coordination.scheme", "hold"), ("solver.method", "exact"), ("duration", 50.0),
    ("mpc.T", 0.05), ("mpc.N", 4), ("mpc.Nu", 1), ("mpc.frame", "leader_start"),
])
def test_reset_rule_matches_reset_fields(paper, path, value):
    new = _changed(paper, path, value)
    why = reset_reason(paper, new)
    assert (why is not None) == (path in RESET_FIELDS), (path, why)
    sim = Simulation(paper)
    sim.step()
    if why is None:
        sim.reconfigure(new)
        assert sim.scenario is new
    else:
        with pytest.raises(ValueError, match=why):
            sim.reconfigure(new)


def test_reset_rule_robots_and_start_poses(paper):
    d = paper.preset.model_dump(mode="json", exclude_none=True)
    d["followers"][0]["pose"][0] += 0.1
    assert reset_reason(paper, core.scenario_from_dict(d)) == "a start pose changed"
    d = paper.preset.model_dump(mode="json", exclude_none=True)
    d["followers"][0]["offset"][0] += 0.1          # the pattern is live
    assert reset_reason(paper, core.scenario_from_dict(d)) is None
    d["followers"] = d["followers"][:4]
    d["graph"] = {"A": [row[:4] for row in d["graph"]["A"][:4]], "B": d["graph"]["B"][:4]}
    assert reset_reason(paper, core.scenario_from_dict(d)) == "the robot count changed"


def test_divergence_rule_closed_cases():
    t = np.arange(30) * 0.1
    decay = np.exp(-t)
    assert metrics.divergence(t, decay, e_max=10) is None
    assert "e_max" in metrics.divergence(t, np.r_[decay[:-1], 11.0], e_max=10)
    assert "non-finite" in metrics.divergence(t, np.r_[decay[:-1], np.nan], e_max=10)
    grow = np.exp(t)
    assert "grew from 1 to" in metrics.divergence(t, grow, e_max=100)
    # within the grace period growth is not yet a divergence; start raises the bar
    assert metrics.divergence(t[:metrics.GROWTH_GRACE], grow[:metrics.GROWTH_GRACE], e_max=100) is None
    assert metrics.divergence(t, grow, e_max=100, start=grow[-1]) is None
    # a transient that decays again is not a divergence
    bump = np.r_[np.linspace(0.1, 0.5, 10), np.linspace(0.5, 0.01, 20)]
    assert metrics.divergence(t, bump, e_max=10) is None
    assert metrics.divergence(t, decay, e_max=10, stopped="engine said so") == "engine said so"


def test_summary_uses_the_divergence_rule(paper_run):
    res = paper_run
    div, why = metrics.diverged(res)
    assert not div and why is None
    assert metrics.divergence(res.t, metrics.consensus_error(res), res.scenario.e_max) is None


def test_field_specs_come_from_the_schema():
    s = field_spec("mpc.T")
    assert (s.kind, s.lo, s.lo_open, s.hi, s.hi_open, s.default) == ("float", 0.0, True, 10.0, False, 0.1)
    assert s.bounds_text() == "0 < T <= 10" and "s" in s.description
    n = field_spec("mpc.N")
    assert n.kind == "int" and n.lo == 1 and not n.lo_open
    f = field_spec("mpc.frame")
    assert f.kind == "choice" and f.choices == ("world", "leader_start") and f.optional
    assert field_spec("coordination.scheme").choices == ("exchange", "hold", "drop")
    assert field_spec("solver.warm_start").kind == "bool"
    assert field_spec("limits.v_min").optional and field_spec("limits.v_min").kind == "float"
    with pytest.raises(KeyError):
        field_spec("mpc.nothing")
