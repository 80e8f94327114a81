"""What the followers know of the leader over an imperfect network (docs/NETWORK.md): a pinned follower
predicts the leader's xi from its latest message, dead-reckoned to now, with the twist that message
carried held over the horizon (the last received twist); not from the leader's true state or twist.
Losses and a leader that changes its twist make the two differ, so the test below can tell them apart."""
from __future__ import annotations

import numpy as np

from core.controller import Controller
from core.model import propagate_xi_physical, transform
from core.simulate import Simulation


def test_pinned_followers_predict_the_leader_from_its_dead_reckoned_message(paper):
    sc = paper.with_preset_changes(duration=4.0, network={"loss": 0.6, "burst": 3.0, "seed": 11},
                                   leader={"pose": list(paper.preset.leader.pose), "v": 0.4, "omega": 0.2,
                                           "schedule": [{"t": 1.0, "v": 0.6, "omega": -0.3}]})
    sim = Simulation(sc)
    ctrl = sim.controller
    net = ctrl.net
    got_by_step, pred_by_step = [], []
    receive, lateral = net.receive, Controller.lateral_problem

    def spy_receive(*a):
        got = receive(*a)
        got_by_step.append((got.pose.copy(), got.age.copy(), got.fresh.copy(), net.k))
        return got

    def spy_lateral(self, z, zL, e2, plan, omega, info, leader_pred=None):
        pred_by_step.append((None if leader_pred is None else leader_pred.copy(), zL.copy(), self.sc.v_L,
                             self.sc.omega_L, self.s))
        return lateral(self, z, zL, e2, plan, omega, info, leader_pred)
    net.receive = spy_receive
    ctrl.lateral_problem = spy_lateral.__get__(ctrl)
    sim.run()
    lead = np.flatnonzero(net.src == sc.M)                   # the leader's links: to the pinned followers
    pinned = net.dst[lead]
    differs = old_twist = 0
    v_sched, w_sched = sc.timeline.twists(sc.steps)
    for (pose, age, _, k), (pred, zL, vL, wL, s) in zip(got_by_step, pred_by_step, strict=True):
        assert pred is not None
        xi = transform(pose[lead], np.zeros((len(lead), 2)), sc.alpha, s)[:, 1:]
        ks = k - age[lead]                                  # the period each leader message was sent in
        want = propagate_xi_physical(xi, v_sched[ks], w_sched[ks], sc.N, sc.T, sc.alpha, s)
        old_twist += int((v_sched[ks] != vL).any())
        np.testing.assert_allclose(pred[pinned], want, rtol=0, atol=1e-12)
        truth = propagate_xi_physical(zL[1:], vL, wL, sc.N, sc.T, sc.alpha, s)
        differs += int(np.abs(pred[pinned] - truth[None]).max() > 1e-6)
    assert differs > 0              # the estimate is not the truth after the twist changed under losses
    assert old_twist > 0            # some steps predict with a twist older than the one now in force
