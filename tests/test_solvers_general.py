"""The exact solvers on general dense QPs, not only the controller's (issue 12): DAQP and the batched
enumeration agree, and both satisfy the KKT conditions, on random strictly convex QPs whose optima have
several active rows, some at the lower and some at the upper bound, and on which have no feasible point."""
from __future__ import annotations

import numpy as np

from core.qp import QP, kkt_residual
from core.solvers import solve_enumerate, solve_exact


def _random_qps(M: int, n: int, m: int, seed: int) -> QP:
    rng = np.random.default_rng(seed)
    L = rng.normal(size=(M, n, n))
    H = L @ np.swapaxes(L, 1, 2) + 0.1 * np.eye(n)
    r = rng.normal(0.0, 3.0, (M, n))
    A = rng.normal(size=(M, m, n))
    c = rng.normal(0.0, 0.5, (M, m))                 # rows centred near 0, the unconstrained optimum far away
    w = rng.uniform(0.1, 1.0, (M, m))
    l, h = c - w, c + w
    l[:, 0] = -np.inf                                # a one-sided row
    return QP(H, r, A, l, h)


def test_daqp_and_the_enumeration_agree_on_random_qps():
    qp = _random_qps(300, 3, 6, seed=5)
    ex, en = solve_exact(qp), solve_enumerate(qp)
    np.testing.assert_array_equal(ex.ok, en.ok)                 # the same QPs found infeasible (6 rows in 3-D)
    both = ex.ok
    assert both.sum() > 150
    np.testing.assert_allclose(ex.x[both], en.x[both], rtol=0, atol=1e-7)
    assert (kkt_residual(qp, ex.x, ex.y)[both] < 1e-7).all() and (en.residual[both] < 1e-7).all()
    Ax = (qp.A @ ex.x[:, :, None])[:, :, 0]
    active = (np.abs(Ax - qp.l) < 1e-9) | (np.abs(Ax - qp.h) < 1e-9)
    assert (active.sum(axis=1) >= 2).sum() > 30                 # optima with two or more active rows
    assert (np.abs(Ax - qp.l) < 1e-9).any() and (np.abs(Ax - qp.h) < 1e-9).any()
