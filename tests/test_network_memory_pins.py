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


def test_the_neighbour_sum_with_every_sender_known_is_the_sum_over_the_links(paper):
    # every sender known (the default bound, 6 lossy periods): Neighbours sums, per receiver i, a_ij times
    # Y_j over its fresh follower links and the link's fixed estimate over its stale ones (a loop over links)
    from core.simulate import Simulation
    sc = paper.with_preset_changes(network={"loss": 0.5, "seed": 1})
    sim = Simulation(sc)
    for _ in range(6):
        sim.step()
    net = sim.controller.net
    net.receive(np.vstack([sim.poses, sim.leader]), np.zeros(sc.M + 1), np.zeros(sc.M + 1))
    fl = np.flatnonzero(net.follower)
    assert net.known.all() and net.use is None and not net.fresh[fl].all() and net.fresh[fl].any()
    rng = np.random.default_rng(0)
    stale, Y = rng.normal(size=(len(fl), 7)), rng.normal(size=(sc.M, 7))
    want = np.zeros_like(Y)
    for n, e in enumerate(fl):
        want[net.dst[e]] += net.w[e] * (Y[net.src[e]] if net.fresh[e] else stale[n])
    np.testing.assert_allclose(net.neighbours(stale)(Y), want, rtol=0, atol=1e-14)


def test_a_live_seed_change_draws_what_a_new_channel_of_that_seed_draws(paper):
    from core.network import Channel, Network
    sc = paper.with_preset_changes(network={"loss": 0.3, "burst": 4, "seed": 1})
    net = Network(sc.preset.network, sc)
    E = len(net.src)
    net.channel.draw()
    new = sc.with_preset_changes(network={"loss": 0.3, "burst": 4, "seed": 9})
    net.configure(new.preset.network, new)
    fresh = Channel(E, 0.3, 4, 9)
    for _ in range(20):
        np.testing.assert_array_equal(net.channel.draw(), fresh.draw())
