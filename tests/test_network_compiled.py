"""The compiled lossy path (issue 22, docs/NETWORK.md "Speed"): an imperfect network's coordination rounds
in the compiled kernel (core.network_kernels) give the numbers of the numpy rounds loop it replaces."""
from __future__ import annotations

import numpy as np
import pytest

from core import network_kernels
from core.simulate import Simulation


def _run(sc, compiled: bool, monkeypatch):
    """A whole run, its network rounds compiled or in Controller._coordinate's numpy loop (everything
    else, the factorisations and propagations, the same compiled code in both)."""
    sim = Simulation(sc)
    ctrl = sim.controller
    assert ctrl.backend == "numba" and ctrl.net is not None
    calls = []

    def numpy_rounds(solver, neigh, c, G, Y0, Wd, Y, rounds, exchange):
        calls.append(1)
        ctrl.backend = "numpy"
        try:
            return ctrl._coordinate(solver, c, G, Y0, Wd, Y, rounds, exchange, neigh)
        finally:
            ctrl.backend = "numba"

    def compiled_rounds(*a):
        calls.append(1)
        return real(*a)
    real = network_kernels.coordinate
    with monkeypatch.context() as m:
        m.setattr(network_kernels, "coordinate", compiled_rounds if compiled else numpy_rounds)
        res = sim.run()
    assert len(calls) == 2 * res.steps          # both subsystems, every step, went through the hook
    return res, sim.controller.net


@pytest.mark.parametrize("scheme", ["exchange", "drop"])
def test_compiled_lossy_rounds_match_the_numpy_loop(paper, scheme, monkeypatch):
    # bursts, range, stale_after short enough for unknown senders (their terms leave the sums), and the
    # leader's schedule changing twice: every branch of the network step
    sc = paper.with_preset_changes(
        duration=8.0, coordination={"scheme": scheme},
        network={"loss": 0.5, "burst": 4.0, "seed": 3, "stale_after": 5, "range": 1.2},
        leader={"pose": list(paper.preset.leader.pose), "v": 0.4, "omega": 0.2,
                "schedule": [{"t": 2.0, "v": 0.6, "omega": -0.3}, {"t": 5.0, "v": 0.3, "omega": 0.25}]})
    a, net_a = _run(sc, True, monkeypatch)
    b, net_b = _run(sc, False, monkeypatch)
    assert net_a.stats() == net_b.stats() and net_a.stats()["lost"] > 0.4 * net_a.stats()["sent"]
    assert net_a.max_age > sc.preset.network.stale_after       # some sender went unknown
    assert np.abs(a.poses - b.poses).max() <= 1e-12
    assert np.abs(a.omega - b.omega).max() <= 1e-12
    assert np.abs(a.v - b.v).max() <= 1e-11                     # u2 -> v scales the rounding by up to ~10
    assert np.abs(a.iterations - b.iterations).max() <= 1


def test_compiled_neighbour_sum_is_the_numpy_one_bit_for_bit(paper):
    # one period with stale links and an unknown sender: the CSR over the extended broadcast (fresh links
    # read Y_j, stale ones their fixed estimate) sums exactly what Neighbours.__call__ sums
    sc = paper.with_preset_changes(network={"loss": 0.5, "seed": 1, "stale_after": 0})
    sim = Simulation(sc)
    for _ in range(6):
        sim.step()
    net = sim.controller.net
    net.receive(np.vstack([sim.poses, sim.leader]), np.zeros(sc.M + 1), np.zeros(sc.M + 1))
    fl = net.follower
    assert not net.fresh[fl].all() and net.fresh[fl].any() and not net.known.all()
    rng = np.random.default_rng(0)
    stale = rng.normal(size=(int(fl.sum()), 7))
    Y = rng.normal(size=(sc.M, 7))
    neigh = net.neighbours(stale)
    indptr, indices, weights = neigh.csr
    Yx = np.vstack([Y, stale])
    plain = np.zeros_like(Y)
    for i in range(sc.M):
        for e in range(indptr[i], indptr[i + 1]):
            plain[i] += weights[e] * Yx[indices[e]]
    np.testing.assert_array_equal(plain, neigh(Y))
