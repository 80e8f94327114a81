"""One information model (issue 22, docs/NETWORK.md "The information model"): every input of
Controller.heading_problem and Controller.lateral_problem over a lossy network, with the leader changing
its twist, is the follower's own, in a message it received, or common knowledge. A plain second model of
what each follower knows is built here from the record alone (true poses, applied inputs, the leader's
schedule, the links' delivered flags) and every input is checked against it, step by step."""
from __future__ import annotations

import numpy as np

from core.controller import Controller
from core.model import propagate_xi_physical, transform, unicycle_step, with_leader
from core.simulate import Simulation


def _spy(sim):
    """Record, per step, the delivered flags and every argument of the two problems (and their outputs)."""
    ctrl, net = sim.controller, sim.controller.net
    log: list[dict] = []
    heading, lateral, receive = Controller.heading_problem, Controller.lateral_problem, net.receive

    def spy_receive(*a):
        got = receive(*a)
        log.append({"k": net.k, "deliv": net.last_delivered.copy()})
        return got

    def spy_h(self, e1, info, omega_L=None):
        log[-1].update(e1=e1.copy(), omega_L=None if omega_L is None else omega_L.copy(), s=self.s,
                       omega_prev=self.omega_prev.copy())
        return heading(self, e1, info, omega_L)

    def spy_l(self, z, zL, e2, plan, omega, info, leader_pred=None):
        out = lateral(self, z, zL, e2, plan, omega, info, leader_pred)
        log[-1].update(z=z.copy(), e2=e2.copy(), plan=plan.copy(), omega=omega.copy(),
                       leader_pred=None if leader_pred is None else leader_pred.copy(),
                       u2_prev=self.u2_prev.copy(), v_prev=self.v_prev.copy(), own=out[1](np.zeros_like(out[4])),
                       Xi_free=out[2].copy(), f=self.f.copy())
        return out
    net.receive = spy_receive
    ctrl.heading_problem = spy_h.__get__(ctrl)
    ctrl.lateral_problem = spy_l.__get__(ctrl)
    return log


def test_every_input_of_both_problems_is_own_received_or_common_knowledge(paper):
    sc = paper.with_preset_changes(
        duration=5.0, network={"loss": 0.6, "burst": 3.0, "seed": 11, "stale_after": 6},
        leader={"pose": list(paper.preset.leader.pose), "v": 0.4, "omega": 0.2,
                "schedule": [{"t": 1.0, "v": 0.6, "omega": -0.3}, {"t": 2.5, "v": 0.3, "omega": 0.25}]})
    sim = Simulation(sc)
    net = sim.controller.net
    log = _spy(sim)
    poses, leader = [], []
    while not sim.done:
        poses.append(sim.poses.copy())
        leader.append(sim.leader.copy())
        sim.step()
    res = sim.result()
    M, N, T, alpha = sc.M, sc.N, sc.T, sc.alpha
    vL, wL = sc.timeline.twists(sc.steps)
    off = np.vstack([sc.offsets, [0.0, 0.0]])
    src, dst, w = net.src, net.dst, net.w
    E = len(src)
    # the plain model: per link, the period of the latest message delivered (-1: none, the design's start)
    last = np.full(E, -1)
    checked_old_twist = unknown_steps = 0
    for k, rec in enumerate(log):
        assert rec["k"] == k
        last = np.where(rec["deliv"], k, last)
        P = with_leader(poses[k], leader[k])
        s = sc.timeline.sign_at(k)
        assert rec["s"] == s                                               # common knowledge: the phase's sign
        z = transform(P, off, alpha, s)
        np.testing.assert_array_equal(rec["z"], z[:-1])                   # own
        v_app = np.vstack([np.zeros((1, M)), res.v])                       # inputs applied before period k
        w_app = np.vstack([np.zeros((1, M)), res.omega])
        np.testing.assert_array_equal(rec["v_prev"], v_app[k])             # own memory
        np.testing.assert_array_equal(rec["omega_prev"], w_app[k])
        np.testing.assert_array_equal(rec["omega"], rec["plan"][:, 0])     # own heading plan
        est = np.empty((E, 3))
        tw = np.empty((E, 2))
        for n in range(E):
            ks = max(last[n], 0)
            j = src[n]
            if j == M:                                                     # the leader: pose and twist of ks
                pose_s, tw[n] = (leader[ks], (vL[ks], wL[ks]))
            else:                                                          # a follower: its pose, applied inputs
                pose_s, tw[n] = (poses[ks][j], (res.v[ks, j], res.omega[ks, j]) if last[n] >= 0 else (0.0, 0.0))
            est[n] = P[j] if last[n] == k else unicycle_step(pose_s, tw[n, 0], tw[n, 1], T * (k - ks))
        known = (k - np.maximum(last, 0) <= 6) | (src == M) | (last < 0)
        unknown_steps += int(not known.all())
        zhat = transform(est, off[src], alpha, s)
        e = np.zeros((M, 3))
        f = np.zeros(M)
        np.add.at(e, dst[known], w[known, None] * (z[dst[known]] - zhat[known]))
        np.add.at(f, dst[known], w[known])
        np.testing.assert_allclose(rec["e1"], e[:, 0], rtol=0, atol=1e-11)      # received, with its age
        np.testing.assert_allclose(rec["e2"], e[:, 1:], rtol=0, atol=1e-11)
        np.testing.assert_array_equal(rec["f"], f)
        lead = np.flatnonzero(src == M)
        wL_i = np.zeros(M)
        wL_i[dst[lead]] = tw[lead, 1]
        np.testing.assert_array_equal(rec["omega_L"], wL_i)                 # the last received twist
        pred = propagate_xi_physical(zhat[lead, 1:], tw[lead, 0], tw[lead, 1], N, T, alpha, s)
        np.testing.assert_allclose(rec["leader_pred"][dst[lead]], pred, rtol=0, atol=1e-11)
        # ... and it is what the lateral QPs use: own = f Xi_free - b_i XiL_i
        want_own = f[:, None] * rec["Xi_free"] - (sc.B[:, None, None] * rec["leader_pred"]).reshape(M, 2 * N)
        np.testing.assert_allclose(rec["own"], want_own, rtol=0, atol=1e-11)
        checked_old_twist += int((tw[lead, 0] != vL[k]).any())
    assert checked_old_twist > 0 and unknown_steps > 3          # the cases that tell the models apart occurred
