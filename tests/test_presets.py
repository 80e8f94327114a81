"""The bundled presets: all valid, the paper's numbers exact, round trips, the scaling graphs."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from core import parse_preset, read_preset
from core.analysis import analyze
from core.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "presets"
ALL = sorted(PRESETS.glob("*.json"))
SCALING = [f"swarm-{g}-{M}.json" for g in ("tree", "chain") for M in (20, 100, 1000)]
EXPECTED = {"paper-section-vi.json", "paper-hold.json", "paper-hold-r1000.json", "no-spanning-tree.json",
            "leader-straight.json", "large-16.json", *SCALING}


def test_expected_presets_are_bundled():
    assert EXPECTED <= {p.name for p in ALL}


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.name)
def test_preset_validates_and_is_described(path):
    p = read_preset(path)
    assert p.name.strip() and len(p.description) > 80
    Scenario.from_preset(p)


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.name)
def test_round_trip(path):
    p = read_preset(path)
    text = p.to_json()
    q = parse_preset(text)
    assert q == p
    assert q.to_json() == text
    assert (q.graph.edges is None) == (p.graph.edges is None)
    assert (q.graph.A is None) == (p.graph.A is None)


def test_bundled_files_are_canonical():
    """The generated files are exactly Preset.to_json (so Save -> Load in the GUI changes nothing)."""
    for path in ALL:
        if path.name == "paper-section-vi.json":
            continue
        assert path.read_text(encoding="utf-8") == read_preset(path).to_json(), path.name


def test_paper_preset_has_the_papers_numbers():
    p = read_preset(PRESETS / "paper-section-vi.json")
    assert p.schema_version == 1
    assert tuple(p.leader.pose) == (3.5, 2.2, 0.0)
    assert p.leader.v == 0.4 and p.leader.omega == 0.2
    assert [tuple(f.pose) for f in p.followers] == [
        (3.5, 2.5, 0.0), (3.8, 2.2, 0.0), (3.3, 1.7, 0.0), (2.4, 1.6, 0.0), (2.5, 1.8, 0.0)]
    c10, s10 = 0.25 * math.cos(math.pi / 10), 0.25 * math.sin(math.pi / 10)
    s5, c5 = 0.25 * math.sin(math.pi / 5), 0.25 * math.cos(math.pi / 5)
    expected = [(0, 0.25), (c10, s10), (s5, -c5), (-s5, -c5), (-c10, s10)]
    got = [tuple(f.offset) for f in p.followers]
    assert np.allclose(got, expected, rtol=0, atol=1e-15)
    assert p.graph.A == [[0, 0, 1, 0, 0], [1, 0, 1, 0, 0], [0, 0, 0, 1, 0], [1, 0, 0, 0, 0], [0, 1, 0, 0, 0]]
    assert p.graph.B == [1, 0, 0, 0, 0]
    m = p.mpc
    assert (m.N, m.Nu, m.Q, m.R, m.T, m.alpha) == (3, 2, 1e4, 10, 0.1, 1.0)
    assert p.duration == 30
    lim = p.limits
    assert (lim.v_max, lim.omega_max, lim.dv_max, lim.domega_max, lim.e_max) == (10, 5, 2, 1, 10)
    assert lim.v_lower == -10
    assert p.coordination.scheme == "exchange"
    sc = Scenario.from_preset(p)
    assert sc.steps == 300
    # D = diag(1, 2, 1, 1, 1) as printed in the paper
    assert np.array_equal(np.diag(sc.F - np.diag(sc.B)), [1, 2, 1, 1, 1])


def _without(d: dict, *paths):
    d = json.loads(json.dumps(d))
    for path in paths:
        node = d
        for k in path[:-1]:
            node = node[k]
        node.pop(path[-1])
    return d


def _paper_dict():
    return json.loads((PRESETS / "paper-section-vi.json").read_text(encoding="utf-8"))


@pytest.mark.parametrize("name, change", [
    ("paper-hold.json", {("coordination", "scheme"): "hold"}),
    ("paper-hold-r1000.json", {("coordination", "scheme"): "hold", ("mpc", "R"): 1000.0}),
    ("leader-straight.json", {("leader", "omega"): 0.0}),
    ("no-spanning-tree.json", {("graph", "A"): [[0, 0, 1, 0, 0], [0, 0, 0, 0, 1], [0, 0, 0, 1, 0],
                                                [1, 0, 0, 0, 0], [0, 1, 0, 0, 0]]}),
])
def test_teaching_variants_differ_from_the_paper_only_as_stated(name, change):
    v = read_preset(PRESETS / name).model_dump(mode="json", exclude_none=True)
    base = read_preset(PRESETS / "paper-section-vi.json").model_dump(mode="json", exclude_none=True)
    for path, value in change.items():
        node = base
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    strip = [("name",), ("description",)]
    assert _without(v, *strip) == _without(base, *strip)


def test_teaching_variants_analysis():
    hold = analyze(Scenario.from_preset(read_preset(PRESETS / "paper-hold.json")))
    assert hold.heading_loop_spectral_radius > 1
    r1000 = analyze(Scenario.from_preset(read_preset(PRESETS / "paper-hold-r1000.json")))
    assert r1000.heading_loop_spectral_radius < 1
    nst = analyze(Scenario.from_preset(read_preset(PRESETS / "no-spanning-tree.json")))
    assert not nst.spanning_tree and nst.unreachable == [2, 5]
    straight = analyze(Scenario.from_preset(read_preset(PRESETS / "leader-straight.json")))
    assert straight.lateral_decay_rate == 0


def _grid_checks(p, M):
    assert len(p.followers) == M
    offs = np.array([f.offset for f in p.followers])
    # distinct slots on a square grid 0.3 m apart, centred on the leader (bounding box centre at 0)
    assert len(np.unique(offs.round(9), axis=0)) == M
    for axis in (0, 1):
        vals = np.unique(offs[:, axis].round(9))
        assert np.allclose(np.diff(vals), 0.3, atol=1e-9)
        assert abs(vals.min() + vals.max()) < 1e-9
    cols = math.ceil(math.sqrt(M))
    assert len(np.unique(offs[:, 0].round(9))) == cols
    # started near their slots: within 5 cm per axis, 0.1 rad
    lead = np.array(p.leader.pose)
    poses = np.array([f.pose for f in p.followers])
    d = poses[:, :2] - (lead[:2] + offs)
    assert np.abs(d).max() <= 0.05 + 1e-9 and np.abs(d).max() > 0
    assert np.abs(poses[:, 2] - lead[2]).max() <= 0.1 + 1e-9
    paper = read_preset(PRESETS / "paper-section-vi.json")
    assert p.mpc == paper.mpc and p.limits == paper.limits
    assert p.leader == paper.leader
    assert p.coordination.scheme == "exchange"
    assert p.graph.A is None and p.graph.edges is not None
    assert p.graph.B == [1] + [0] * (M - 1)


@pytest.mark.parametrize("name", SCALING)
def test_scaling_presets_structure(name):
    p = read_preset(PRESETS / name)
    M = int(name.rsplit("-", 1)[1].split(".")[0])
    _grid_checks(p, M)
    assert p.duration == 30
    edges = sorted(tuple(int(x) for x in e) for e in p.graph.edges)
    if "-tree-" in name:
        assert edges == sorted((k // 2, k) for k in range(2, M + 1))
    else:
        assert edges == sorted((k - 1, k) for k in range(2, M + 1))
    sc = Scenario.from_preset(p)
    from core.graph import has_spanning_tree
    assert has_spanning_tree(sc.A, sc.B)
    # edges [j, i]: follower i receives from j
    assert sc.A[1, 0] == 1 and sc.A[0, 1] == 0


def test_large_16_structure():
    p = read_preset(PRESETS / "large-16.json")
    _grid_checks(p, 16)
    edges = sorted(tuple(int(x) for x in e) for e in p.graph.edges)
    assert edges == sorted((k // 2, k) for k in range(2, 17))
    offs = np.array([f.offset for f in p.followers])
    assert sorted(np.unique(offs[:, 0].round(9))) == [-0.45, -0.15, 0.15, 0.45]


def test_large_16_converges_within_its_duration():
    import core
    from core.metrics import summarize
    sc = Scenario.from_preset(read_preset(PRESETS / "large-16.json"))
    s = summarize(core.simulate(sc), analyze(sc))
    assert s["converged"] and s["violations"] == 0
    assert s["settling_time"]["1e-2"] is not None and s["settling_time"]["1e-2"] < sc.duration


@pytest.mark.parametrize("name", ["swarm-tree-1000.json", "swarm-chain-1000.json"])
def test_1000_presets_run_a_few_steps(name):
    import core
    sc = Scenario.from_preset(read_preset(PRESETS / name))
    sim = core.Simulation(sc)
    for _ in range(3):
        sim.step()
    assert sim.stopped is None and np.isfinite(sim.poses).all()


def test_generator_is_deterministic():
    """presets/make_scaling.py reproduces the committed files byte for byte."""
    sys.path.insert(0, str(PRESETS))
    try:
        import make_scaling
    finally:
        sys.path.remove(str(PRESETS))
    for name, data in make_scaling.all_presets().items():
        assert parse_preset(data).to_json() == (PRESETS / name).read_text(encoding="utf-8"), name
