"""coordination.order (core.topo, issue 25 item 3): the topological pass on acyclic graphs reaches the Jacobi
rounds' fixed point; cycles keep the rounds; without the option every result is what it was, bit for bit."""
import copy
import json
from dataclasses import replace

import numpy as np
import pytest

import core
from core import topo
from core.controller import Controller
from core.preset import PresetError
from core.scenario import scenario_from_dict

PRESETS = "presets"


def _A(M, edges):
    """A (M, M) from 1-based edges [j, i] (i receives from j), as presets write them."""
    A = np.zeros((M, M))
    for j, i in edges:
        A[i - 1, j - 1] = 1.0
    return A


def test_levels_by_hand():
    chain = topo.levels(_A(3, [[1, 2], [2, 3]]))
    assert chain.order.tolist() == [0, 1, 2] and chain.starts.tolist() == [0, 1, 2, 3]
    # 1 -> 2, 1 -> 3, 2 -> 4, 3 -> 4, 4 -> 5, 1 -> 5: levels {1}, {2, 3}, {4}, {5}
    dag = topo.levels(_A(5, [[1, 2], [1, 3], [2, 4], [3, 4], [4, 5], [1, 5]]))
    assert [g.tolist() for g in dag.groups()] == [[0], [1, 2], [3], [4]]
    # listed in reverse (R3 -> R2 -> R1): the order follows the edges, not the numbering
    assert topo.levels(_A(3, [[3, 2], [2, 1]])).order.tolist() == [2, 1, 0]
    assert [g.tolist() for g in topo.levels(np.zeros((3, 3))).groups()] == [[0, 1, 2]]
    assert topo.levels(_A(3, [[1, 2], [2, 3], [3, 1]])) is None
    assert topo.levels(_A(4, [[1, 2], [2, 3], [3, 2], [1, 4]])) is None     # a 2-cycle behind a level
    assert topo.plan_levels(None, _A(2, [[1, 2]])) is None and topo.plan_levels("jacobi", _A(2, [[1, 2]])) is None


def _dag_preset():
    """The 5-chain's robots on a DAG with several in-neighbours per robot (R4 hears R2 and R3, R5 hears R4
    and R1), the leader pinning R1 and R3."""
    d = json.loads(open(f"{PRESETS}/swarm-chain-5.json").read())
    d["graph"] = {"edges": [[1, 2], [1, 3], [2, 4], [3, 4], [4, 5], [1, 5]], "B": [1, 0, 1, 0, 0]}
    d["name"] = "dag-5"
    return d


def _design(name):
    if name == "dag":
        return _dag_preset()
    return json.loads(open(f"{PRESETS}/swarm-{name}.json").read())


def _with(data, **co):
    d = copy.deepcopy(data)
    d["coordination"] = {**d.get("coordination", {}), **co}
    return d


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("name", ["chain-20", "tree-20", "dag"])
def test_topological_pass_reaches_the_jacobi_fixed_point(name, backend):
    """From the same states and controller memory (every 5th step of a Jacobi run), one step with the
    topological pass and one with Jacobi rounds to their stopping rule give the same inputs within the
    coordination tolerance; the pass's plans pass the rounds' own check in its first round."""
    data = _with(_design(name), max_rounds=1000, order="jacobi")
    sc = scenario_from_dict(data)
    sc_topo = replace(sc, order="topological")
    sim = core.Simulation(sc)
    sim.controller = Controller(sc, backend=backend)
    worst, hops = 0.0, 0
    for k in range(16):
        if k % 5 == 0:
            poses, lead = sim.poses.copy(), sim.leader.copy()
            jac, top = copy.deepcopy(sim.controller), copy.deepcopy(sim.controller)
            top.configure(sc_topo)
            vj, wj, ij = jac.step(poses, lead)
            vt, wt, it = top.step(poses, lead)
            assert ij.plan_change[0] < sc.coord_tol and ij.plan_change[1] < sc.coord_tol
            assert it.rounds == [2, 2], it.rounds                       # the pass, and one round that checks it
            assert it.plan_change[0] < sc.coord_tol and it.plan_change[1] < sc.coord_tol
            worst = max(worst, np.abs(vt - vj).max(), np.abs(wt - wj).max())
            hops = max(hops, *ij.rounds)
        sim.step()
    assert worst <= sc.coord_tol, worst
    assert hops >= 3                         # the Jacobi rounds did need several hops: the comparison is not empty


def test_topological_run_follows_the_jacobi_run_and_is_compiled_like_numpy():
    """What the user gets (the trajectory, the applied inputs) over a 3 s run of the 20-chain: the same
    within 1e-8 m / 1e-8 in inputs, at 2 rounds a step instead of about 21; compiled and numpy agree."""
    data = _with(_design("chain-20"), order="jacobi")
    data["duration"] = 3.0
    runs = {}
    for order, backend in (("jacobi", "auto"), ("topological", "numba"), ("topological", "numpy")):
        sc = scenario_from_dict(_with(data, order=order))
        sim = core.Simulation(sc)
        sim.controller = Controller(sc, backend=backend)
        runs[order, backend] = sim.run()
    j, t, tn = runs["jacobi", "auto"], runs["topological", "numba"], runs["topological", "numpy"]
    assert j.rounds.mean() > 15 and (t.rounds == 2).all() and (tn.rounds == 2).all()
    assert np.isfinite(t.poses).all()
    for r in (t, tn):
        assert np.abs(r.poses - j.poses).max() < 1e-8
        assert np.abs(r.v - j.v).max() < 1e-8 and np.abs(r.omega - j.omega).max() < 1e-8
        assert (r.plan_change < 1e-10).all()
    assert np.abs(t.poses - tn.poses).max() < 1e-9


def test_topological_pass_with_the_exact_solver():
    """DAQP (the numpy path, one batch per level): the same increments as the Jacobi rounds to 1e-10."""
    data = _with(_dag_preset(), order="jacobi")
    data["solver"] = {"method": "exact"}
    data["duration"] = 1.0
    j = core.Simulation(scenario_from_dict(data)).run()
    t = core.Simulation(scenario_from_dict(_with(data, order="topological"))).run()
    assert (t.rounds == 2).all() and j.rounds.max() >= 3
    assert np.abs(t.v - j.v).max() < 1e-10 and np.abs(t.omega - j.omega).max() < 1e-10


def test_without_the_option_every_result_is_what_it_was():
    """No coordination.order (and 'jacobi', its neutral value): the same run bit for bit and the same JSON
    text (sweep run ids); 'auto' on the paper's cyclic graph keeps the rounds, also bit for bit."""
    base = _design("chain-5")
    base["duration"] = 2.0
    plain = scenario_from_dict(base)
    assert "order" not in plain.preset.to_json()
    r0 = core.Simulation(plain).run()
    r1 = core.Simulation(scenario_from_dict(_with(base, order="jacobi"))).run()
    for f in ("poses", "v", "omega", "rounds", "iterations", "plan_change"):
        assert np.array_equal(getattr(r0, f), getattr(r1, f)), f
    paper = json.loads(open(f"{PRESETS}/paper-section-vi.json").read())
    paper["duration"] = 1.0
    p0 = core.Simulation(scenario_from_dict(paper)).run()
    p1 = core.Simulation(scenario_from_dict(_with(paper, order="auto"))).run()
    assert p0.rounds.max() > 2
    for f in ("poses", "v", "omega", "rounds", "iterations", "plan_change"):
        assert np.array_equal(getattr(p0, f), getattr(p1, f)), f


def test_topological_on_a_cycle_is_refused_by_name():
    paper = json.loads(open(f"{PRESETS}/paper-section-vi.json").read())
    with pytest.raises(PresetError) as e:
        scenario_from_dict(_with(paper, order="topological"))
    assert any("coordination.order" in m and "cycle" in m for m in e.value.errors), e.value.errors
    with pytest.raises(PresetError) as e:
        scenario_from_dict(_with(paper, order="gauss"))
    assert any("coordination.order" in m for m in e.value.errors), e.value.errors


def test_auto_falls_back_to_the_rounds_where_a_phase_has_a_cycle():
    """The 5-chain with 'auto' and an edge event R5 -> R1 at 1 s (a cycle): 2 rounds a step before it,
    the Jacobi rounds after it."""
    data = _with(_design("chain-5"), order="auto")
    data["duration"] = 2.0
    data["events"] = [{"t": 1.0, "edge": [5, 1], "weight": 1.0}]
    r = core.Simulation(scenario_from_dict(data)).run()
    k = int(round(1.0 / r.scenario.T))
    assert (r.rounds[:k] == 2).all()
    assert r.rounds[k + 1:].min() > 2


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_topological_pass_over_a_lossy_network(backend):
    """A lossy network (30 % of the messages lost): stale links read fixed estimates, fresh ones this
    pass's plans; the run follows the Jacobi rounds' run to 1e-8 at 2 rounds a step."""
    data = _with(_design("chain-20"), order="jacobi")
    data["duration"] = 2.0
    data["network"] = {"loss": 0.3, "seed": 3}
    runs = []
    for order in ("jacobi", "topological"):
        sc = scenario_from_dict(_with(data, order=order))
        sim = core.Simulation(sc)
        sim.controller = Controller(sc, backend=backend)
        runs.append(sim.run())
    j, t = runs
    assert j.rounds.max() > 5 and (t.rounds <= 2).all()
    assert np.isfinite(t.poses).all() and np.abs(t.poses - j.poses).max() < 1e-8
    assert np.abs(t.v - j.v).max() < 1e-8 and np.abs(t.omega - j.omega).max() < 1e-8


def test_the_analysis_says_which_order_runs():
    """check's words on the 1000-chain: the rounds cannot make the plans consistent (and 'auto' is named as
    the way out); in topological order one pass does."""
    from core.analysis import analyze
    sc = core.load_preset(f"{PRESETS}/swarm-chain-1000.json")
    jac = " ".join(analyze(sc).sentences("exchange"))
    assert "plans stay inconsistent" in jac and "coordination.order to 'auto'" in jac
    top = " ".join(analyze(replace(sc, order="auto")).sentences("exchange"))
    assert "topological order" in top and "1000 hops" in top and "inconsistent" not in top


def test_the_command_line_refuses_topological_on_a_cycle(tmp_path, capsys):
    """check and run: exit 2, the field named, nothing written; the same file with 'auto' checks fine."""
    from app.cli import main
    paper = json.loads(open(f"{PRESETS}/paper-section-vi.json").read())
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_with(paper, order="topological")), encoding="utf-8")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr()
    assert "coordination.order" in err.err and "cycle" in err.err and err.out == "" and "Traceback" not in err.err
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out)]) == 2
    assert "coordination.order" in capsys.readouterr().err and not (out / "summary.json").exists()
    good = tmp_path / "good.json"
    good.write_text(json.dumps(_with(paper, order="auto")), encoding="utf-8")
    assert main(["check", str(good)]) == 0


def test_bench_scaling_prints_both_orders(capsys):
    """`bench --scaling --quick`: per graph and size a Jacobi row and a topological row; the pass takes 2
    rounds a step with consistent plans where the chain of 100 needs its 101 rounds; the times are finite."""
    from app import bench
    assert bench.main(["--scaling", "--quick"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "target chain 1000 <= 100 ms" in lines[0] and "load average" in lines[0]
    rows = [ln.split() for ln in lines[3:] if ln.strip()]
    got = {(r[0], int(r[1]), r[2]): r for r in rows}
    assert set(got) == {(g, M, o) for g in ("tree", "chain") for M in (5, 20, 100) for o in ("jacobi", "topological")}
    for (_, _, order), r in got.items():
        assert np.isfinite(float(r[3])) and float(r[3]) > 0 and r[6] == "True"
        if order == "topological":
            assert r[5] == "2.0/2.0"
    assert min(float(x) for x in got["chain", 100, "jacobi"][5].split("/")) >= 100     # one round per hop
