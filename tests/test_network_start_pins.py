"""Pins for core/network.py's survivors of the seeded mutation sample (issue 22; docs/NETWORK.md "Mutation
testing of the network and the timeline"): what a network reads before its first period and after a live
change of links, as the GUI's status line shows it (app.gui.network_look.network_status)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np


def _status(net) -> str:
    from app.gui.network_look import network_status
    return network_status(net)


def test_before_its_first_period_a_network_reads_every_link_up_a_tree_and_no_counts(paper):
    # a live session draws the status line before the first step: every link up, the graph's tree, nothing
    # sent yet (lost_fraction 0.0, not a division by zero)
    from core.network import Network, links
    sc = paper.with_preset_changes(network={"loss": 0.5, "seed": 1})
    net = Network(sc.preset.network, sc)
    E = len(links(sc.A, sc.B)[0])
    assert E == 7
    assert _status(net) == (" Network now: 7 of 7 links carried this period's message; spanning tree of those "
                            "links: yes.")
    assert net.stats() == {"sent": 0, "delivered": 0, "lost": 0, "lost_fraction": 0.0, "out_of_range": 0,
                           "max_age": 0, "time_without_spanning_tree": 0.0, "periods": 0}
    assert net.sent.shape == net.delivered.shape == (sc.M + 1, sc.M)      # [sender (the leader last), receiver]
    assert net.sent.dtype.kind == net.delivered.dtype.kind == "i"           # counts, as documented
    assert (net.sent == 0).all() and (net.delivered == 0).all() and net.link_rows() == []


def test_a_live_change_of_links_reads_every_new_link_up_until_its_first_period(paper):
    # period 0: only the first link's message delivered; then the graph loses its last follower link: the
    # new links read up
    from core.network import Network
    sc = paper.with_preset_changes(network={"loss": 0.5, "seed": 1})
    net = Network(sc.preset.network, sc)
    E, M = len(net.src), sc.M
    net_src0, net_dst0 = net.src[0], net.dst[0]
    assert net_src0 < M                      # a follower link
    net.channel.draw = lambda: np.arange(E) > 0
    net.receive(np.zeros((M + 1, 3)), np.zeros(M + 1), np.zeros(M + 1))
    net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.4, 0.2)
    assert _status(net).startswith(" Network now: 1 of 7 links carried") and _status(net).endswith("**NO**.")
    A = sc.A.copy()
    i, j = np.argwhere(A > 0)[-1]
    A[i, j] = 0.0
    net.configure(sc.preset.network, replace(sc, A=A))
    assert len(net.src) == 6
    assert _status(net).startswith(" Network now: 6 of 6 links carried this period's message")
    # the counts of the old links are kept: 7 sent, 1 delivered; links.csv's rows name them, leader last
    first = (int(net_src0), int(net_dst0))
    assert int(net.sent.sum()) == 7 and int(net.delivered.sum()) == 1
    names = [f"R{n + 1}" for n in range(M)] + ["L"]
    followers = sorted((names[j], names[i], 1, int((j, i) == first), int((j, i) != first))     # j -> i
                       for i, j in zip(*np.nonzero(sc.A), strict=True))
    pins = [("L", names[i], 1, 0, 1) for i in np.flatnonzero(sc.B > 0)]
    assert net.link_rows() == followers + pins and len(followers) == 6
    assert ("L", "R1", 1, 0, 1) in net.link_rows() and sum(r[3] for r in net.link_rows()) == 1


def test_a_follower_nobody_links_to_keeps_its_zero_row_of_the_neighbour_sums(paper):
    # the last follower hears nobody (no follower link into it, no pin): the sums over the links into each
    # follower still have M rows, its row zero, whether every sender is in use (the graph's weights) or some
    # are unknown (silent for more than stale_after = 2 periods: the weights of the links in use)
    from core.network import Network
    sc0 = paper.with_preset_changes(network={"loss": 0.5, "seed": 1, "stale_after": 2})
    M = sc0.M
    A, B = sc0.A.copy(), sc0.B.copy()
    A[M - 1, :], B[M - 1] = 0.0, 0.0
    sc = replace(sc0, A=A, B=B)
    net = Network(sc.preset.network, sc)
    E, Ef = len(net.src), int(net.follower.sum())
    net.channel.draw = iter([np.zeros(E, bool)] + [np.ones(E, bool)] * 10).__next__
    P, zero = np.zeros((M + 1, 3)), np.zeros(M + 1)
    Y = np.arange(2.0 * M).reshape(M, 2) + 1.0
    in_use = []
    for _ in range(6):
        net.receive(P, zero, zero)
        got = net.neighbours(np.ones((Ef, 2)))(Y)
        assert got.shape == (M, 2) and (got[M - 1] == 0).all()
        assert (got[:M - 1] != 0).any() == (net.use is None)     # every follower sender unknown: all rows zero
        in_use.append(net.use is None)
        net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.4, 0.2)
    assert in_use == [True, True, True, False, False, False]


def _delivering(paper, delay: int):
    """The paper's case on a lossy network with this delay (periods) whose channel delivers every message: the
    scenario, the network, and the poses (M + 1, 3) and speeds (M + 1,) of zeros it is handed."""
    from core.network import Network
    sc = paper.with_preset_changes(network={"loss": 0.5, "delay": delay, "seed": 1})
    net = Network(sc.preset.network, sc)
    E, M = len(net.src), sc.M
    net.channel.draw = lambda: np.zeros(E, bool)
    return sc, net, np.zeros((M + 1, 3)), np.zeros(M + 1)


def test_with_a_delay_of_two_the_message_carries_the_speeds_applied_not_the_planned_ones(paper):
    # the safety filter changes the speeds after send: the message of that period, delivered two periods
    # later, carries the applied speeds (0.1 m/s), not the planned ones (0.3 m/s)
    sc, net, P, zero = _delivering(paper, 2)
    M, fl = sc.M, net.follower
    for k in range(4):
        got = net.receive(P, zero, zero)
        if k >= 2:                      # the message of period k - 2
            np.testing.assert_array_equal(got.v[fl], np.full(fl.sum(), 0.1 * (k - 1)))
            np.testing.assert_array_equal(got.v[~fl], np.full((~fl).sum(), 0.4))
        net.send(np.zeros(M), np.full(M, 0.3 * (k + 1)), np.zeros((M, sc.N)), 0.4, 0.2)
        net.applied(np.full(M, 0.1 * (k + 1)))


def test_a_live_change_that_keeps_the_links_and_the_delay_keeps_the_messages_in_flight(paper):
    # delay 1, every message delivered: from period 1 on each receiver uses the message of the period
    # before (age 1); a live change of the loss at period 3 keeps the ring, so period 2's message arrives
    sc, net, P, zero = _delivering(paper, 1)
    M = sc.M
    ages = []
    for k in range(5):
        if k == 3:
            net.configure(sc.with_preset_changes(network={"loss": 0.2, "delay": 1, "seed": 1}).preset.network, sc)
        ages.append(int(net.receive(P, zero, zero).age.max()))
        net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.4, 0.2)
    assert ages == [0, 1, 1, 1, 1] and net.channel.loss == 0.2


def test_a_live_change_of_one_links_sender_is_a_change_of_links(paper):
    # the same receivers (dst), one sender moved: the network now carries the new link, counted apart
    from core.network import Network
    sc = paper.with_preset_changes(network={"loss": 0.5, "seed": 1})
    net = Network(sc.preset.network, sc)
    M = sc.M
    i, j = np.argwhere(sc.A > 0)[0]
    j2 = next(c for c in range(M) if c not in (i, j) and sc.A[i, c] == 0)
    A = sc.A.copy()
    A[i, j2], A[i, j] = A[i, j], 0.0
    P, zero = np.zeros((M + 1, 3)), np.zeros(M + 1)
    for change in (None, replace(sc, A=A)):
        if change is not None:
            old_dst = net.dst.copy()
            net.configure(sc.preset.network, change)
            np.testing.assert_array_equal(net.dst, old_dst)
        net.channel.draw = lambda: np.zeros(len(net.src), bool)
        net.receive(P, zero, zero)
        net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.4, 0.2)
    rows = {(r[0], r[1]): r[2:] for r in net.link_rows()}
    assert rows[(f"R{j2 + 1}", f"R{i + 1}")] == (1, 1, 0) and rows[(f"R{j + 1}", f"R{i + 1}")] == (1, 1, 0)


def test_without_a_range_messages_csv_says_no_message_was_out_of_range(paper):
    # no range: the log's out_of_range column is 0 for every message, lost or delivered
    from core.network import Network, message_rows
    sc = paper.with_preset_changes(network={"loss": 0.5, "seed": 1})
    assert sc.preset.network.range is None
    net = Network(sc.preset.network, sc)
    net.keep_log = True
    E, M = len(net.src), sc.M
    P, zero = np.zeros((M + 1, 3)), np.zeros(M + 1)
    for _ in range(4):
        net.receive(P, zero, zero)
        net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.4, 0.2)
    rows = list(message_rows(net.log, M))
    assert len(rows) == 4 * E and {r[4] for r in rows} == {0} and {r[3] for r in rows} == {0, 1}
