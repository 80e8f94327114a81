"""The controller's imperfect-network path (Controller._network_step, docs/NETWORK.md) against the perfect
path where the two must agree: every message delivered at once gives the same run, the same coordination
rounds and the same GPNN iterations (the warm starts and factors carried over alike), for every scheme."""
from __future__ import annotations

import numpy as np
import pytest

from core.controller import Controller
from core.simulate import Simulation


@pytest.mark.parametrize("scheme", ["exchange", "hold", "drop"])
def test_everything_delivered_gives_the_perfect_run_rounds_and_iterations(paper, scheme):
    base = paper.with_preset_changes(duration=8.0, coordination={"scheme": scheme},
                                     mpc={} if scheme == "exchange" else {"R": 1000.0})
    ref = Simulation(base).run()
    res = Simulation(base.with_preset_changes(network={"range": 1e5})).run()
    assert res.network is not None and res.network["lost"] == 0 and res.network["max_age"] == 0
    for name in ("poses", "v", "omega", "plan_change"):
        np.testing.assert_allclose(getattr(res, name), getattr(ref, name), rtol=0, atol=1e-12, err_msg=name)
    for name in ("rounds", "iterations", "max_iterations"):
        np.testing.assert_array_equal(getattr(res, name), getattr(ref, name), err_msg=name)
    if scheme == "exchange":     # the rounds and the network's iterations are there to be compared
        assert ref.rounds[:, 0].max() > 1 and ref.rounds[:, 1].max() > 1 and ref.iterations.sum() > 0


def test_a_step_measures_the_state_itself_when_not_given_it(paper):
    """Controller.step(poses, leader) over a lossy network: the same speeds as with the measurement given."""
    sc = paper.with_preset_changes(duration=2.0, network={"loss": 0.3, "seed": 2})
    sim = Simulation(sc)
    given, own = Controller(sc), Controller(sc)
    assert given.net is not None
    for _ in range(4):
        v1, w1, _ = given.step(sim.poses, sim.leader, given.measure(sim.poses, sim.leader))
        v2, w2, _ = own.step(sim.poses, sim.leader)
        np.testing.assert_array_equal(v1, v2)
        np.testing.assert_array_equal(w1, w2)
        sim.step()
    assert np.abs(v1).max() > 0
