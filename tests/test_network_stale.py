"""Bounded belief (issue 22, docs/NETWORK.md "Bounded belief"): a silent follower is dead-reckoned for at
most stale_after periods, then it is unknown and its term leaves the receiver's sums; the leader and
never-heard senders are exempt; a follower left without a path to the leader over the links in use is cut
off and stops. The default changes nothing on the bundled lossy preset."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from core.analysis import network_sentences
from core.controller import Controller
from core.cutoff import reached
from core.model import transform, with_leader
from core.network import Network
from core.preset import Network as NetSpec
from core.preset import PresetError
from core.scenario import load_preset
from core.simulate import Simulation

PRESETS = Path(__file__).resolve().parents[1] / "presets"


def _forced(net, lost_by_period):
    """Make the network's channel lose exactly lost_by_period[k] (E,) bool in period k."""
    it = iter(lost_by_period)
    net.channel.draw = lambda: np.array(next(it), dtype=bool)


def test_a_silent_follower_becomes_unknown_after_stale_after_periods(paper):
    sa = 3
    net = Network(NetSpec(loss=0.1, seed=1, stale_after=sa), paper)
    E, M = len(net.src), paper.M
    j = int(np.flatnonzero(net.src < M)[0])             # one follower link, silent from period 1 on
    lead = int(np.flatnonzero(net.src == M)[0])
    lost = [np.zeros(E, bool)] + [np.eye(E, dtype=bool)[j] | np.eye(E, dtype=bool)[lead]] * 8
    _forced(net, lost)
    P = np.zeros((M + 1, 3))
    for k in range(9):
        got = net.receive(P, np.full(M + 1, 0.3), np.zeros(M + 1))
        assert got.age[j] == k and got.age[lead] == k
        assert bool(got.known[j]) == (k <= sa)            # dead-reckoned up to stale_after, then unknown
        assert got.known[lead]                            # the leader: never bounded
        assert got.known[np.arange(E) != j].all()
        if k <= sa:
            assert net.use is None
        else:
            g, gf, f = net.use
            w = net.w.copy()
            w[j] = 0.0
            want = np.zeros(M)
            np.add.at(want, net.dst, w)
            np.testing.assert_array_equal(f, want)        # the diagonal of F over the links in use
            np.testing.assert_array_equal(g.toarray()[:, j], 0.0)
            Y = np.arange(M * 2, dtype=float).reshape(M, 2)
            got_sum = net.neighbours(np.zeros((int(net.follower.sum()), 2)))(Y)
            fresh = net.fresh[net.follower]
            want_sum = np.zeros((M, 2))
            for s_, d_, w_, fr in zip(net.src[net.follower], net.dst[net.follower], w[net.follower], fresh,
                                      strict=True):
                want_sum[d_] += w_ * (Y[s_] if fr else 0.0)
            np.testing.assert_allclose(got_sum, want_sum, atol=1e-15)
        net.send(np.zeros(M), np.full(M, 0.3), np.zeros((M, paper.N)), 0.3, 0.0)


def test_a_sender_never_heard_is_known_from_the_design(paper):
    net = Network(NetSpec(loss=0.1, seed=1, stale_after=1), paper)
    E, M = len(net.src), paper.M
    _forced(net, [np.ones(E, bool)] * 5)                 # nothing ever arrives
    for _ in range(5):
        got = net.receive(np.zeros((M + 1, 3)), np.zeros(M + 1), np.zeros(M + 1))
        net.send(np.zeros(M), np.zeros(M), np.zeros((M, paper.N)), 0.0, 0.0)
    assert got.age.min() == 4 and got.known.all() and net.use is None


def test_the_controllers_errors_leave_the_unknown_senders_out(paper):
    """e1 and e2 handed to the QPs: sum over the links in use of w (z_i - z^_j), recomputed here."""
    sc = paper.with_preset_changes(duration=3.0, network={"loss": 0.6, "burst": 6.0, "seed": 4, "stale_after": 2})
    sim = Simulation(sc)
    ctrl, net = sim.controller, sim.controller.net
    seen = []
    heading, lateral = Controller.heading_problem, Controller.lateral_problem

    def spy_h(self, e1, info, omega_L=None):
        seen.append([e1.copy(), None, self.f.copy()])
        return heading(self, e1, info, omega_L)

    def spy_l(self, z, zL, e2, *a, **k):
        seen[-1][1] = e2.copy()
        return lateral(self, z, zL, e2, *a, **k)
    ctrl.heading_problem = spy_h.__get__(ctrl)
    ctrl.lateral_problem = spy_l.__get__(ctrl)
    receive = net.receive
    got_by_step = []
    net.receive = lambda *a: (got_by_step.append(receive(*a)), got_by_step[-1])[1]
    states = []
    while not sim.done:
        states.append((sim.poses.copy(), sim.leader.copy()))
        sim.step()
    partial = 0
    for (poses, leader), got, (e1, e2, f) in zip(states, got_by_step, seen, strict=True):
        z = transform(with_leader(poses, leader), np.vstack([sc.offsets, [0, 0]]), sc.alpha, ctrl.s)
        zhat = transform(got.pose, np.vstack([sc.offsets, [0, 0]])[net.src], sc.alpha, ctrl.s)
        zhat[got.fresh] = z[net.src[got.fresh]]
        e = np.zeros((sc.M, 3))
        fw = np.zeros(sc.M)
        for n, (d_, w_) in enumerate(zip(net.dst, net.w, strict=True)):
            if got.known[n]:
                e[d_] += w_ * (z[d_] - zhat[n])
                fw[d_] += w_
        partial += int(not got.known.all())
        np.testing.assert_allclose(e1, e[:, 0], atol=1e-12)
        np.testing.assert_allclose(e2, e[:, 1:], atol=1e-12)
        np.testing.assert_array_equal(f, fw)              # the QPs are scaled by the weights in use
    assert partial > 3
    np.testing.assert_array_equal(ctrl.f, np.diag(sc.F))  # restored after every step


def test_cut_off_over_the_network_follows_the_links_in_use_and_brakes(paper):
    sc = paper.with_preset_changes(duration=12.0, network={"loss": 0.5, "burst": 8.0, "seed": 3, "stale_after": 3})
    sim = Simulation(sc)
    net = sim.controller.net
    want = []
    ever = np.zeros(sc.M, bool)
    while not sim.done:
        u2_prev, w_prev = sim.controller.u2_prev.copy(), sim.controller.omega_prev.copy()
        sim.step()
        r = reached(net.src, net.dst, net.known, sc.M)     # the links in use of the period just run
        want.append(ever & ~r)
        ever |= r
        cut = sim.controller.cutoff.cut
        if cut.any():
            w = sim.controller.omega_prev[cut]
            assert np.all(np.abs(w - w_prev[cut]) <= sc.domega_max + 1e-12)
            assert np.all(np.abs(sim.controller.u2_prev[cut] - u2_prev[cut]) <= sc.dv_max + 1e-12)
            assert np.all(np.abs(w) <= np.abs(w_prev[cut]) + 1e-15)
    res = sim.result()
    np.testing.assert_array_equal(res.cut_off, np.array(want))
    spells = np.diff(res.cut_off.astype(int), axis=0)
    assert res.cut_off.any() and (spells == -1).any()      # cut off, then a path came back


def test_the_default_bound_changes_nothing_on_the_bundled_lossy_preset():
    sc = load_preset(PRESETS / "paper-lossy.json")
    assert sc.network.stale_after == 50
    base = Simulation(sc).run()
    free = Simulation(sc.with_preset_changes(network={**sc.preset.network.model_dump(), "stale_after": 100000})).run()
    for name in ("poses", "v", "omega", "e1", "e2"):
        np.testing.assert_array_equal(getattr(base, name), getattr(free, name), err_msg=name)
    assert not base.cut_off.any() and base.network["max_age"] == 42
    short = Simulation(sc.with_preset_changes(duration=15.0, network={**sc.preset.network.model_dump(),
                                                                     "stale_after": 10})).run()
    assert not np.array_equal(short.poses, base.poses[:151])   # a shorter bound does act on it


def test_the_range_analysis_names_single_in_neighbours():
    sc = load_preset(PRESETS / "paper-lossy.json")
    text = " ".join(network_sentences(sc))
    assert "R3 <- R4, R4 <- R1, R5 <- R2 each hear a single in-neighbour" in text
    assert "at most 50 periods (5 s)" in text
    two = sc.with_preset_changes(graph={"A": [[0, 0, 1, 0, 0], [1, 0, 1, 0, 0], [0, 1, 0, 1, 0], [1, 0, 0, 0, 1],
                                              [0, 1, 0, 1, 0]], "B": [1, 0, 0, 0, 0]})
    assert "single in-neighbour" not in " ".join(network_sentences(two))
    assert "single in-neighbour" not in " ".join(network_sentences(sc.with_preset_changes(
        network={"range": None})))                          # without a range it cannot leave one


@pytest.mark.parametrize("bad,msg", [(-1, "network.stale_after: Input should be greater than or equal to 0"),
                                     (1.5, "network.stale_after")])
def test_stale_after_is_validated(paper, bad, msg):
    with pytest.raises(PresetError, match=msg.replace(".", r"\.")):
        paper.with_preset_changes(network={"loss": 0.1, "stale_after": bad})


ISSUE_CASE = {"radius": 0.05, "avoid": True, "obstacles": [{"center": [4.628, 5.4314], "radius": 0.08}]}


def test_the_issues_case_no_longer_diverges():
    """paper-lossy with bodies, avoidance and an obstacle at (4.628, 5.4314) (issue 22) diverged with a final
    shape error of 2.45 m while R3 chased R4's phantom. With the joint safety QP (the default filter) and
    the bound on belief it ends undiverged, nobody cut off, within a few cm of the shape."""
    sc = load_preset(PRESETS / "paper-lossy.json").with_preset_changes(safety=ISSUE_CASE)
    from core.metrics import summarize
    s = summarize(Simulation(sc).run())
    assert not s["diverged"] and "cut_off" not in s
    assert s["final"]["shape_error"] < 0.1


def test_the_issues_case_names_its_cut_off_followers_and_they_stand_still():
    """The same case with the per-robot filter (safety.solve 'each'), which still lets the group oscillate:
    R4 -> R3 goes silent for good. With the bound R3 no longer chases R4's phantom for 17 s; it is cut
    off, stops and is named. (The run still diverges: docs/NETWORK.md, "Bounded belief".)"""
    sc = load_preset(PRESETS / "paper-lossy.json").with_preset_changes(safety={**ISSUE_CASE, "solve": "each"})
    res = Simulation(sc).run()
    from core.metrics import summarize
    s = summarize(res)
    cut = s["cut_off"]
    assert 3 in cut["followers"]
    if s["diverged"]:
        assert s["diverged_reason"].endswith(cut["text"])
    for i in cut["followers"]:
        assert res.v[-1, i - 1] == 0.0 and res.omega[-1, i - 1] == 0.0
        since = int(round(cut["since"][cut["followers"].index(i)] / sc.T))
        assert np.abs(res.v[since + 2:, i - 1]).max() == 0.0          # stopped within two periods, and held
