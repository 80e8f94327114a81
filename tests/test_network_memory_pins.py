"""Pins for core/network.py's survivors of the seeded mutation sample (issue 22; docs/NETWORK.md "Mutation
testing of the network and the timeline"): bounded belief with a delay."""
from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_a_sender_heard_once_then_silent_becomes_unknown_after_stale_after_periods(paper, delay):
    # period 0's messages all delivered (they arrive at period `delay`), then every message lost: a follower
    # sender's age at period k is k (its message of period 0 is the latest); it stays known up to age
    # stale_after = 3, and is unknown after; the leader's links are never bounded
    from core.network import Network
    sc = paper.with_preset_changes(network={"loss": 0.5, "delay": delay, "seed": 1, "stale_after": 3})
    net = Network(sc.preset.network, sc)
    E, M = len(net.src), sc.M
    net.channel.draw = iter([np.zeros(E, bool)] + [np.ones(E, bool)] * 10).__next__
    P, zero = np.zeros((M + 1, 3)), np.zeros(M + 1)
    fl = net.follower
    assert fl.any() and (~fl).any()
    for k in range(8):
        got = net.receive(P, zero, zero)
        if k >= delay:
            np.testing.assert_array_equal(got.age, np.where(got.fresh, 0, k))
        want_known = np.where(fl, k <= 3, True) if k >= delay else np.ones(E, bool)
        np.testing.assert_array_equal(got.known, want_known, err_msg=f"period {k}")
        net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.4, 0.2)
