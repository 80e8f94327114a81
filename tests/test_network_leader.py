"""What the followers know of the leader over an imperfect network (docs/NETWORK.md): a pinned follower
predicts the leader's xi from its latest message, dead-reckoned to now, with the leader's current twist
held over the horizon; not from the leader's true state. Losses and a leader that changes its twist make
the two differ, so the test below can tell them apart."""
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
        got_by_step.append((got.pose.copy(), got.age.copy(), got.fresh.copy()))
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
    differs = 0
    for (pose, age, _), (pred, zL, vL, wL, s) in zip(got_by_step, pred_by_step, strict=True):
        assert pred is not None
        xi = transform(pose[lead], np.zeros((len(lead), 2)), sc.alpha, s)[:, 1:]
        want = propagate_xi_physical(xi, np.full(len(lead), vL), np.full(len(lead), wL), sc.N, sc.T, sc.alpha, s)
        np.testing.assert_allclose(pred[pinned], want, rtol=0, atol=1e-12)
        truth = propagate_xi_physical(zL[1:], vL, wL, sc.N, sc.T, sc.alpha, s)
        differs += int(np.abs(pred[pinned] - truth[None]).max() > 1e-6)
    assert differs > 0              # the estimate is not the truth after the twist changed under losses
