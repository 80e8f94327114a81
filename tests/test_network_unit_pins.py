"""Pins for core/network.py's survivors of mutation testing (issue 22; README "Mutation testing")."""
from __future__ import annotations

import numpy as np
import pytest

from core.network import run_lengths


def test_run_lengths_counts_any_nonzero_entry_as_lost():
    # lost given as counts per period (0: delivered, any other: lost) is read as its truth value
    counts = np.array([[0, 3, 3, 0, 1], [2, 0, 0, 5, 7]])
    np.testing.assert_array_equal(run_lengths(counts), [2, 1, 1, 2])
    np.testing.assert_array_equal(run_lengths(counts), run_lengths(counts != 0))


def _net(paper, delay):
    from core.network import Network
    sc = paper.with_preset_changes(network={"loss": 0.5, "delay": delay, "seed": 1})
    return sc, Network(sc.preset.network, sc)


@pytest.mark.parametrize("delay", [0, 1])
def test_a_message_carries_the_applied_speeds_not_the_planned_ones(paper, delay):
    # period 0: plan v, the filter applies v2 (Network.applied); period 1: with delay 0 every message is
    # lost, so the receivers dead-reckon from period 0's; with delay 1 period 0's messages arrive. Either
    # way the speeds they hold are the applied ones, the leader's its own twist
    sc, net = _net(paper, delay)
    E, M = len(net.src), sc.M
    seq = iter([np.zeros(E, bool), np.full(E, delay == 0)])
    net.channel.draw = lambda: next(seq)
    P = np.zeros((M + 1, 3))               # poses do not matter here (no range)
    zero = np.zeros(M + 1)
    net.receive(P, zero, zero)
    v, v2 = np.full(M, 0.3), np.arange(1.0, M + 1.0)
    net.send(np.zeros(M), v, np.zeros((M, sc.N)), 0.4, 0.2)
    net.applied(v2)
    got = net.receive(P, zero, zero)
    assert not got.fresh.any()
    fl = net.follower
    np.testing.assert_array_equal(got.v[fl], v2[net.src[fl]])
    np.testing.assert_array_equal(got.v[~fl], 0.4)
