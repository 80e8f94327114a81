"""The design analysis: spectral radius per strongly connected component equals the whole matrix's."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

import core
from core.analysis import _component, _heading_gains, analyze, heading_loop
from core.graph import has_spanning_tree, hops_from_leader


@st.composite
def designs(draw):
    M = draw(st.integers(2, 7))
    A = draw(arrays(np.int64, (M, M), elements=st.integers(0, 1))).astype(float)
    np.fill_diagonal(A, 0)
    B = np.zeros(M)
    B[draw(st.integers(0, M - 1))] = 1.0
    scheme = draw(st.sampled_from(["hold", "exchange", "drop"]))
    R = draw(st.sampled_from([10.0, 100.0, 1000.0]))
    return A, B, scheme, R


@given(d=designs())
@settings(max_examples=60, deadline=None)
def test_component_decomposition_matches_whole_matrix(d, paper):
    A, B, scheme, R = d
    M = len(B)
    data = paper.preset.model_dump(mode="json", exclude_none=True)
    data["followers"] = [{"pose": [3.5 + 0.1 * i, 2.0, 0.0], "offset": [0.1 * i, 0.0]} for i in range(M)]
    data["graph"] = {"A": A.tolist(), "B": B.tolist()}
    data["coordination"]["scheme"] = scheme
    data["mpc"]["R"] = R
    sc = core.scenario_from_dict(data)
    rho, jac = heading_loop(sc)
    g1, g2, KL = _heading_gains(sc)
    whole, whole_jac = _component(sc, np.arange(M), g1, g2, KL)
    # A defective eigenvalue of the whole matrix (a Jordan block of size k) is only good to ~eps^(1/k):
    # followers with the same in-neighbourhood have identical blocks, so a chain of k such hops (L -> R1 ->
    # R2 -> R6 in a saved failing example, k = 3: 0.2539200 against 0.2539210) gives a block of size k.
    k = max(1, int(hops_from_leader(A, B).max())) if has_spanning_tree(A, B) else 2
    tol = max(1e-6, 2 * np.finfo(float).eps ** (1 / k))
    assert rho == pytest.approx(whole, rel=tol, abs=tol)
    if scheme == "exchange":
        assert jac == pytest.approx(whole_jac, rel=tol, abs=tol)


def test_large_chain_and_tree_are_analysed(paper):
    sc = core.load_preset(core.__path__[0] + "/../presets/swarm-chain-1000.json")
    a = analyze(sc)
    assert a.spanning_tree and a.heading_loop_spectral_radius < 1
    assert a.exchange_iteration_radius == 0.0        # acyclic: the plan exchange terminates (nilpotent)


def test_transient_gain_flags_string_unstable_chains(paper):
    """NOTES: on chains of 20+ robots 'hold' is string-unstable even at R = 1000 (the spectral radius
    alone says stable); the simulation diverges and the analysis says so beforehand."""
    from core.metrics import summarize
    chain = core.load_preset(core.__path__[0] + "/../presets/swarm-chain-20.json")
    hold = chain.with_preset_changes(coordination={"scheme": "hold"}, mpc={"R": 1000.0}, duration=15.0)
    a = analyze(hold)
    assert a.heading_loop_spectral_radius < 1 and a.transient_gain > 100
    assert any("String stability: NO" in s for s in a.sentences("hold"))
    assert summarize(core.simulate(hold), a)["diverged"]
    ex = analyze(chain)
    assert ex.transient_gain < 2


def test_no_spanning_tree_is_blamed_on_the_graph_not_on_R():
    # issue 9: hold R = 1000 with B = 0 gave "spectral radius 1.000 > 1 ... DIVERGES ... raise R"
    import json
    from pathlib import Path
    d = json.loads((Path(__file__).resolve().parents[1] / "presets" / "paper-hold-r1000.json").read_text())
    d["graph"]["B"] = [0] * len(d["followers"])
    for scheme in ("hold", "exchange"):
        d["coordination"]["scheme"] = scheme
        sc = core.scenario_from_dict(d)
        an = analyze(sc)
        assert abs(an.heading_loop_spectral_radius - 1) < 1e-6
        heading = next(x for x in an.sentences(scheme) if x.startswith("Heading loop"))
        assert "marginal" in heading and "cannot reach" in heading, heading
        assert "DIVERGES" not in heading and "raise R" not in heading, heading


def test_stability_curve_crosses_one_where_notes_say():
    # NOTES item 3: hold with Q = 1e4 has spectral radius 1.65 at R = 10 and is stable for R > 134
    from pathlib import Path

    import numpy as np

    import core
    from core.analysis import boundary_crossings, radius_sweep
    sc = core.load_preset(Path(__file__).resolve().parents[1] / "presets" / "paper-hold.json")
    R = np.array([10.0, 100.0, 133.0, 135.0, 1000.0])
    r = radius_sweep(sc, R)
    assert abs(r[0] - 1.6513) < 1e-3 and r[1] > 1 > r[3] and r[2] > 1 and r[4] < 1
    (cross,) = boundary_crossings(R, r)
    assert 133.0 < cross < 135.0
    assert boundary_crossings([1.0, 2.0], [0.5, 0.6]) == []
    stop = radius_sweep(sc, R, cancelled=lambda: True)
    assert np.isnan(stop).all()
