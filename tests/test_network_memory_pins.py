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


def test_time_without_a_spanning_tree_is_the_periods_without_one_times_T(paper):
    # periods 0-6: every message lost (no tree); periods 7-9: all delivered (the graph's tree)
    from core.network import Network
    sc = paper.with_preset_changes(network={"loss": 0.5, "seed": 1})
    net = Network(sc.preset.network, sc)
    E, M = len(net.src), sc.M
    net.channel.draw = iter([np.ones(E, bool)] * 7 + [np.zeros(E, bool)] * 3).__next__
    P, zero = np.zeros((M + 1, 3)), np.zeros(M + 1)
    for _ in range(10):
        net.receive(P, zero, zero)
        net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.4, 0.2)
    st = net.stats()
    assert st["periods"] == 10 and st["sent"] == 10 * E and st["delivered"] == 3 * E
    assert st["time_without_spanning_tree"] == 7 * sc.T and sc.T == 0.1


def _periods(net, sc, n, plan=None):
    P, zero = np.zeros((sc.M + 1, 3)), np.zeros(sc.M + 1)
    for _ in range(n):
        got = net.receive(P, zero, zero)
        net.send(np.zeros(sc.M), np.zeros(sc.M), np.zeros((sc.M, sc.N)) if plan is None else plan, 0.4, 0.2)
    return got


def test_a_network_keeps_its_per_period_log_only_when_its_owner_asks(paper):
    # a live session's network runs for ever: no log unless asked (a whole run's Simulation asks)
    from core.network import Network
    sc = paper.with_preset_changes(network={"loss": 0.5, "seed": 1})
    net = Network(sc.preset.network, sc)
    _periods(net, sc, 5)
    assert net.log == []
    net.keep_log = True
    _periods(net, sc, 2)
    assert [row[0] for row in net.log] == [5, 6]


def test_a_delayed_message_brings_its_senders_heading_plan_shifted_by_its_age(paper):
    # delay 1, every message delivered: at period 1 the receivers use period 0's messages (age 1); each
    # follower sender's plan is the one it sent, shifted one step and held at its end; the leader's its omega
    from core.network import Network
    sc = paper.with_preset_changes(network={"loss": 0.5, "delay": 1, "seed": 1})
    net = Network(sc.preset.network, sc)
    E, M, N = len(net.src), sc.M, sc.N
    net.channel.draw = lambda: np.zeros(E, bool)
    plan = np.arange(M * N, dtype=float).reshape(M, N) / 10.0
    _periods(net, sc, 1, plan)
    got = _periods(net, sc, 1, plan)
    np.testing.assert_array_equal(got.age, 1)
    fl = net.follower
    shifted = np.concatenate([plan[:, 1:], plan[:, -1:]], axis=1)
    np.testing.assert_array_equal(got.plan[fl], shifted[net.src[fl]])
    np.testing.assert_array_equal(got.plan[~fl], 0.2)
