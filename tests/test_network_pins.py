"""Behaviours of core/network.py and core/timeline.py that earlier tests let through (issue 22: each of
these was a surviving mutant): the chain's stationary start, the range on the distance (not its square),
the spanning-tree check along the links' direction, a failed follower losing its pin, and the phases'
figures over the live followers only."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from core.metrics import shape_error, summarize
from core.network import Channel, Network, chain
from core.preset import Network as NetSpec
from core.scenario import load_preset
from core.simulate import Simulation
from core.timeline import at_step

PRESETS = Path(__file__).resolve().parents[1] / "presets"


@pytest.mark.parametrize("loss,burst", [(0.3, 4.0), (0.1, 8.0)])
def test_the_chain_starts_in_its_stationary_distribution(loss, burst):
    n = 40000
    first = Channel(n, loss, burst, seed=5).draw()
    sd = math.sqrt(loss * (1 - loss) / n)
    assert abs(first.mean() - loss) < 5 * sd              # p_gb = loss / (burst (1 - loss)) would be far lower
    assert chain(loss, burst)[0] < loss - 10 * sd
    # the second period follows the chain: P(lost | lost before) = 1 - 1 / burst
    ch = Channel(n, loss, burst, seed=6)
    a, b = ch.draw(), ch.draw()
    p = b[a].mean()
    assert abs(p - (1 - 1 / burst)) < 5 * math.sqrt(p * (1 - p) / a.sum())


def _two(range_, gap):
    """One follower pinned to the leader at distance gap (m), a Network with this range and no loss."""
    sc = load_preset(PRESETS / "paper-section-vi.json")
    sc = sc.with_preset_changes(followers=[{"pose": [0.0, 0.0, 0.0], "offset": [0.0, 0.0]}],
                                graph={"A": [[0.0]], "B": [1.0]})
    net = Network(NetSpec(range=range_), sc)
    P = np.array([[0.0, 0.0, 0.0], [gap * 0.6, gap * 0.8, 0.0]])       # the leader at distance gap
    return net, P


@pytest.mark.parametrize("range_,gap,inside", [(1.2, 1.1, True), (1.2, 1.25, False), (0.5, 0.6, False),
                                               (0.5, 0.45, True), (2.0, 2.0, True)])
def test_range_is_on_the_distance_not_its_square(range_, gap, inside):
    net, P = _two(range_, gap)
    got = net.receive(P, np.zeros(2), np.zeros(2))
    assert bool(got.fresh[0]) is inside
    assert net.out_of_range == (0 if inside else 1)


def test_the_spanning_tree_check_follows_the_links_direction(paper):
    net = Network(NetSpec(loss=0.1), paper)
    up = np.ones(len(net.src), bool)
    assert net._tree(up)
    into3 = (net.dst == 2)                                 # R3's only in-link (R4 -> R3)
    assert into3.sum() == 1 and ((net.src == 2)).any()     # ... while R3 still sends to others
    assert not net._tree(up & ~into3)                      # undirected, R3 would still be reached
    assert not net._tree(up & ~(net.src == paper.M))       # no leader link: nobody reached


def test_a_failed_pinned_follower_loses_its_pin(paper):
    sc = paper.with_preset_changes(events=[{"t": 1.0, "fail": 1}])
    ph = at_step(sc, 10)
    assert ph.B[0] == 0.0 and not ph.F[0].any() and ph.failed[0]
    assert at_step(sc, 9).B[0] == 1.0


def test_the_phases_figures_count_only_the_live_followers(paper):
    sc = paper.with_preset_changes(duration=20.0, events=[{"t": 10.0, "fail": 5}])
    res = Simulation(sc).run()
    p = summarize(res)["phases"][1]
    last = res.poses[-1]
    live = shape_error(last[:4], sc.offsets[:4])
    every = shape_error(last, sc.offsets)
    assert p["shape_error"] == pytest.approx(float(live), abs=1e-15) and every > 10 * live
    err_live = max(np.abs(res.e1[100:, :4]).max(axis=1).max(), np.abs(res.e2[100:, :4]).max())
    assert p["peak_error"] == pytest.approx(float(err_live), abs=1e-15)
    assert p["failed_followers"] == [5]
