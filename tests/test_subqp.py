"""The controller's QP batches as data (issue 12): what SubQP says of each robot's problem, checked against
the problem's definition (predicted errors, the cost (15)), not against the code that builds it."""
from __future__ import annotations

import numpy as np
import pytest
from test_engine_checks import _mid

from core.subqp import StepInfo


@pytest.mark.parametrize("which", ["heading", "lateral"])
def test_explicit_qp_is_the_prediction_error_problem(paper, which):
    """SubQP.qp(e_free), the QP the exact solver gets: its error rows hold exactly when the predicted errors
    e = e_free + S du lie in [-e_max, e_max], rows dropped are free, and its objective 1/2 du'H du + r'du is
    Q |e|^2 + R |du|^2 up to the constant Q |e_free|^2 (the cost (15) of the paper with the increments du)."""
    sc = paper.with_preset_changes(limits={"e_max": 2.0})
    sim = _mid(sc, 3)
    ctrl = sim.controller
    z, zL, e1, e2 = ctrl.measure(sim.poses, sim.leader)
    rng = np.random.default_rng(3)
    if which == "heading":
        sub, _ = ctrl.heading_problem(e1, StepInfo())
    else:
        sub, *_ = ctrl.lateral_problem(z, zL, e2, np.full((sc.M, sc.N), 0.2), np.full(sc.M, 0.2), StepInfo())
    M, q, n = sub.S.shape
    assert np.isfinite(sub.l0[:, sub.erows]).all()             # no robot's rows given way before (errors < e_max)
    efree = rng.normal(0.0, 2.0, (M, q))
    du = rng.normal(0.0, 0.01, (M, n))
    qp = sub.qp(efree)
    e = efree + (sub.S @ du[:, :, None])[:, :, 0]
    Ax = (qp.A @ du[:, :, None])[:, :, 0][:, sub.erows]
    lo, hi = Ax >= qp.l[:, sub.erows], Ax <= qp.h[:, sub.erows]
    assert np.array_equal(lo, e >= -sc.e_max - 1e-15) and np.array_equal(hi, e <= sc.e_max + 1e-15)
    assert (~lo).any() and (~hi).any() and (lo & hi).any()            # both sides cut somewhere
    f = 0.5 * np.einsum("mi,mij,mj->m", du, qp.H, du) + np.einsum("mi,mi->m", qp.r, du)
    cost = sc.Q * (e ** 2).sum(axis=1) + sc.R * (du ** 2).sum(axis=1) - sc.Q * (efree ** 2).sum(axis=1)
    np.testing.assert_allclose(f, cost, rtol=1e-9, atol=1e-12)
    dropped = np.zeros(M, bool)
    dropped[1] = True
    qd = sub.qp(efree, dropped)
    assert np.isinf(qd.l[1, sub.erows]).all() and np.isinf(qd.h[1, sub.erows]).all()
    assert np.array_equal(qd.l[~dropped], qp.l[~dropped]) and np.array_equal(qd.h[~dropped], qp.h[~dropped])


def test_unreachable_heading_bounds_are_counted_for_the_heading_subsystem(paper):
    """omega(k-1) far outside +-omega_max with small increments: the heading rows are widened to the reachable
    edge and counted as the heading subsystem's (StepInfo index 0), the lateral one's stay 0."""
    sc = paper.with_preset_changes(limits={"omega_max": 1.0, "domega_max": 0.05})
    sim = _mid(sc, 3)
    ctrl = sim.controller
    z, zL, e1, e2 = ctrl.measure(sim.poses, sim.leader)
    ctrl.omega_prev = ctrl.omega_prev.copy()
    ctrl.omega_prev[2] = 1.5                       # 0.5 rad/s above the bound, 0.05 rad/s per step allowed
    info = StepInfo()
    sub, _ = ctrl.heading_problem(e1, info)
    assert info.relaxed == [1, 0] and info.relaxed_rows[0] >= 1 and info.relaxed_rows[1] == 0
    # widened to the reachable edge: omega(k) <= 1.5 - domega_max, the lowest it can reach
    assert sub.h0[2, 0] == pytest.approx(-sc.domega_max, abs=1e-15)
    assert np.isfinite(sub.l0[2, sub.erows]).all()           # the error rows stay
