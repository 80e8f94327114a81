"""The per-robot QPs (37) against a brute-force prediction, and the GPNN against an exact solver."""
import numpy as np
import pytest

import core
from core.subqp import StepInfo
from core.model import propagate_xi_physical, xi_rhs
from core.qp import QP, kkt_residual, objective, relax_chain
from core.solvers import solve_exact, solve_gpnn


def _mid_run(sc, steps=7):
    sim = core.Simulation(sc)
    for _ in range(steps):
        sim.step()
    return sim


def _explicit_cost_heading(sc, ctrl, e1, i, du, Om_hat):
    """Brute force: Euler-predict e1_i over N steps (NOTES item 4) and sum (30)."""
    w_prev = ctrl.omega_prev
    e = e1[i]
    cost = 0.0
    preds = []
    for p in range(sc.N):
        w_i = w_prev[i] + du[: min(p, sc.Nu - 1) + 1].sum()
        nb = sum(sc.A[i, j] * Om_hat[j, p] for j in range(sc.M))
        e = e + sc.T * (sc.F[i, i] * w_i - nb - sc.B[i] * sc.omega_L)
        preds.append(e)
        cost += sc.Q * e * e
    return cost + sc.R * float(du @ du), np.array(preds)


def _explicit_cost_lateral(sc, ctrl, z, zL, i, du, plan, omega):
    """Brute force: Euler-predict xi_i with its planned omega, neighbours with held physical inputs."""
    s = ctrl.s
    xi = z[i, 1:].copy()
    nbs = propagate_xi_physical(z[:, 1:], ctrl.v_prev, omega, sc.N, sc.T, sc.alpha, s)
    lead = propagate_xi_physical(zL[1:], sc.v_L, sc.omega_L, sc.N, sc.T, sc.alpha, s)
    cost = 0.0
    preds = []
    for p in range(sc.N):
        u2 = ctrl.u2_prev[i] + du[: min(p, sc.Nu - 1) + 1].sum()
        xi = xi + sc.T * xi_rhs(xi, plan[i, p], u2, sc.alpha, s)
        e = sc.F[i, i] * xi - sum(sc.A[i, j] * nbs[j, p] for j in range(sc.M)) - sc.B[i] * lead[p]
        preds.append(e)
        cost += sc.Q * float(e @ e)
    return cost + sc.R * float(du @ du), np.concatenate(preds)


@pytest.mark.parametrize("scheme", ["hold", "exchange"])
def test_heading_qp_matches_brute_force(paper, scheme):
    sc = paper.with_preset_changes(coordination={"scheme": scheme})
    sim = _mid_run(sc)
    ctrl = sim.controller
    z, zL, e1, e2 = ctrl.measure(sim.poses, sim.leader)
    sub, efree = ctrl.heading_problem(e1, StepInfo())
    rng = np.random.default_rng(1)
    Om_hat = ctrl.omega_prev[:, None] + rng.normal(0, 0.1, (sc.M, sc.N))   # any neighbour plans
    qp = sub.qp(efree(Om_hat))
    for i in range(sc.M):
        consts = []
        for _ in range(6):
            du = rng.normal(0, 0.3, sc.Nu)
            J, preds = _explicit_cost_heading(sc, ctrl, e1, i, du, Om_hat)
            consts.append(J - objective(qp.take([i]), du[None])[0] * 1.0)
            # the e rows of A du + e_free are the predicted errors
            rows = qp.A[i] @ du
            assert np.allclose(rows[sc.Nu:sc.Nu + sc.N], preds - efree(Om_hat)[i], atol=1e-12)
            assert np.allclose(rows[:sc.Nu], np.cumsum(du)) and np.allclose(rows[-sc.Nu:], du)
        assert np.ptp(consts) < 1e-8 * max(1.0, abs(consts[0]))


def test_lateral_qp_matches_brute_force(paper):
    sc = paper.with_preset_changes(coordination={"scheme": "hold"})
    sim = _mid_run(sc, 12)
    ctrl = sim.controller
    z, zL, e1, e2 = ctrl.measure(sim.poses, sim.leader)
    rng = np.random.default_rng(2)
    plan = ctrl.omega_prev[:, None] + rng.normal(0, 0.2, (sc.M, sc.N))
    omega = plan[:, 0]
    sub, efree, Xi_free, X, Xi_hat = ctrl.lateral_problem(z, zL, e2, plan, omega, StepInfo())
    ef = efree(Xi_hat)
    qp = sub.qp(ef)
    for i in range(sc.M):
        consts = []
        for _ in range(6):
            du = rng.normal(0, 0.5, sc.Nu)
            J, preds = _explicit_cost_lateral(sc, ctrl, z, zL, i, du, plan, omega)
            consts.append(J - objective(qp.take([i]), du[None])[0])
            rows = qp.A[i] @ du
            assert np.allclose(rows[sc.Nu:sc.Nu + 2 * sc.N] + ef[i], preds, atol=1e-10)
        assert np.ptp(consts) < 1e-8 * max(1.0, abs(consts[0]))
    # the u2 bounds map the v limits exactly at the first step (NOTES item 6)
    k2 = 1 + sc.alpha ** 2
    v_lo = sc.v_min - 0 * z[:, 2]
    lo_u2 = qp.l[:, 0] + ctrl.u2_prev
    assert np.allclose(lo_u2 + k2 * omega * z[:, 2], np.maximum(v_lo, lo_u2 + k2 * omega * z[:, 2]))


def random_paper_qps(n_qp, seed=0):
    """QPs with the paper's shapes (N = 3, N_u = 2, lateral: 10 rows) and bounds tight enough that
    constraints are active at the optimum in most of them."""
    rng = np.random.default_rng(seed)
    N, Nu, T, Q, R = 3, 2, 0.1, 1e4, 10.0
    Lam = np.maximum(np.arange(N)[:, None] - np.arange(Nu)[None, :] + 1, 0)
    f = rng.choice([1.0, 2.0], n_qp)
    # lateral-like sensitivities: T f Lam in the z2 rows plus small couplings in the z3 rows
    S = np.zeros((n_qp, 2 * N, Nu))
    S[:, 0::2] = T * f[:, None, None] * Lam * (1 + rng.normal(0, 0.05, (n_qp, N, Nu)))
    S[:, 1::2] = T * T * f[:, None, None] * Lam * rng.normal(0, 0.3, (n_qp, N, Nu))
    H = 2 * (Q * np.swapaxes(S, 1, 2) @ S + R * np.eye(Nu))
    A = np.concatenate([np.broadcast_to(np.tril(np.ones((Nu, Nu))), (n_qp, Nu, Nu)), S,
                        np.broadcast_to(np.eye(Nu), (n_qp, Nu, Nu))], axis=1)
    efree = rng.normal(0, 1.0, (n_qp, 2 * N))
    r = 2 * Q * (np.swapaxes(S, 1, 2) @ efree[:, :, None])[:, :, 0]
    u_prev = rng.uniform(-1.0, 1.0, n_qp)
    lo_u, hi_u = -2.0 + 0 * u_prev, 2.0 + 0 * u_prev
    dmax = rng.uniform(0.05, 0.5, n_qp)
    # feasible by construction: x_f satisfies every row, the error bounds sit just outside it
    x_f = rng.uniform(-1, 1, (n_qp, Nu)) * dmax[:, None]
    e_f = np.abs(efree + (S @ x_f[:, :, None])[:, :, 0]).max(axis=1)
    emax = e_f + rng.uniform(0.01, 0.5, n_qp)
    l = np.concatenate([(lo_u - u_prev)[:, None].repeat(Nu, 1), -emax[:, None] - efree, -dmax[:, None].repeat(Nu, 1)], 1)
    h = np.concatenate([(hi_u - u_prev)[:, None].repeat(Nu, 1), emax[:, None] - efree, dmax[:, None].repeat(Nu, 1)], 1)
    qp = QP(H, r, A, l, h)
    return qp


def test_gpnn_matches_exact_on_10000_random_qps():
    qp = random_paper_qps(10000, seed=3)
    ex = solve_exact(qp)
    assert ex.ok.all(), "the generator gives feasible QPs"
    active = (np.abs(ex.y) > 1e-9).any(axis=1)
    assert active.mean() > 0.8, f"only {active.mean():.0%} of the QPs have an active constraint"
    gp = solve_gpnn(qp, tol=1e-10, max_iter=200000)
    assert gp.ok.all()
    err = np.abs(gp.x - ex.x).max()
    assert err < 1e-7, err
    assert gp.residual.max() < 1e-8, gp.residual.max()
    assert ex.residual.max() < 1e-8
    # an optimum is an optimum: equal objective values
    assert np.allclose(objective(qp, gp.x), objective(qp, ex.x), rtol=1e-9, atol=1e-9)


def test_kkt_residual_detects_wrong_points():
    qp = random_paper_qps(200, seed=4)
    ex = solve_exact(qp)
    good = ex.ok
    shifted = kkt_residual(qp, ex.x + 1e-3, ex.y)
    assert (shifted[good] > 1e-5).all()
    assert (ex.residual[good] < 1e-8).all()


def test_kkt_residual_known_terms():
    """Hand-built 1-row-active QPs (H = I, A = I, bounds [-1, 1]) whose residual is one known term each:
    an exact KKT point (0), stationarity off by 0.1, a bound missed by 0.25, a lower-bound multiplier 0.4
    away from a point 0.1 inside (0.1), an upper-bound multiplier 0.5 away from a point 0.2 inside (0.2).
    Different values per QP: the residual is per QP, not the batch's largest."""
    M, n = 5, 2
    H = np.broadcast_to(np.eye(n), (M, n, n)).copy()
    A = H.copy()
    l, h = np.full((M, n), -1.0), np.full((M, n), 1.0)
    h[:, 1] = np.inf                            # an infinite bound on the inactive second row
    x = np.array([[-1.0, 0], [-1.0, 0], [-1.25, 0], [-0.9, 0], [0.8, 0]])
    y = np.array([[0.2, 0], [0.3, 0], [0.0, 0], [0.4, 0], [-0.5, 0]])
    r = np.array([[1.2, 0], [1.2, 0], [1.25, 0], [1.3, 0], [-1.3, 0]])     # H x + r = A'y except QP 1
    res = kkt_residual(QP(H, r, A, l, h), x, y)
    np.testing.assert_allclose(res, [0.0, 0.1, 0.25, 0.1, 0.2], rtol=0, atol=1e-15)


def test_objective_known_values():
    """1/2 x'Hx + r'x per QP: H = [[2, 1], [1, 4]], r = (1, -3) at x = (1, 2): 1/2 (2 + 4 + 16) + 1 - 6 = 6;
    at x = (-1, 0.5) with r = (0, 2): 1/2 (2 - 1 + 1) + 1 = 2."""
    H = np.array([[[2.0, 1.0], [1.0, 4.0]]] * 2)
    r = np.array([[1.0, -3.0], [0.0, 2.0]])
    x = np.array([[1.0, 2.0], [-1.0, 0.5]])
    qp = QP(H, r, np.zeros((2, 1, 2)), np.zeros((2, 1)), np.zeros((2, 1)))
    np.testing.assert_allclose(objective(qp, x), [6.0, 2.0], rtol=0, atol=1e-15)
    assert qp.batch == 2 and qp.take(np.array([False, True])).r.tolist() == [[0.0, 2.0]]


def test_relax_chain_touching_edge_is_not_relaxed():
    """A bound the increments reach exactly (b = lo, a = hi) is reachable: nothing is widened or counted;
    the mask is boolean (M,) also when nothing needs relaxing."""
    lo = np.array([[1.0, 1.0], [-9.0, -9.0]])
    hi = np.array([[3.0, 3.0], [-1.0, -1.0]])
    lo2, hi2, relaxed = relax_chain(lo, hi, np.array([0.0, 0.0]), -1.0, 1.0)
    assert relaxed.dtype == bool and relaxed.tolist() == [False, False]
    assert np.array_equal(lo2, lo) and np.array_equal(hi2, hi)
    _, _, none = relax_chain(lo * 0 - 1, hi * 0 + 1, np.zeros(2), -1.0, 1.0)
    assert none.dtype == bool and none.shape == (2,) and not none.any()


def test_relax_chain_makes_unreachable_bounds_reachable():
    lo = np.array([[5.0, 5.0], [-1.0, -1.0]])
    hi = np.array([[6.0, 6.0], [1.0, 1.0]])
    u_prev = np.array([0.0, 0.0])
    lo2, hi2, relaxed = relax_chain(lo, hi, u_prev, -2.0, 2.0)
    assert relaxed.tolist() == [True, False]
    assert lo2[0].tolist() == [2.0, 4.0]        # as far towards 5 as increments of 2 allow
    assert np.array_equal(lo2[1], lo[1]) and np.array_equal(hi2[1], hi[1])


def test_batched_enumeration_matches_daqp():
    from core.solvers import solve_enumerate
    qp = random_paper_qps(2000, seed=5)
    ex, en = solve_exact(qp), solve_enumerate(qp)
    assert en.ok.all() and np.abs(en.x - ex.x).max() < 1e-9
    assert en.residual.max() < 1e-8


def test_gpnn_warm_start_from_the_exact_multipliers():
    """y0 in unscaled units: started at DAQP's multipliers the network is (nearly) at rest at once."""
    qp = random_paper_qps(300, seed=11)
    ex = solve_exact(qp)
    cold, warm = solve_gpnn(qp), solve_gpnn(qp, y0=ex.y)
    assert cold.ok.all() and warm.ok.all()
    assert np.abs(warm.x - ex.x).max() < 1e-8
    assert warm.iterations.sum() < 0.05 * cold.iterations.sum(), (warm.iterations.sum(), cold.iterations.sum())


def test_enumeration_with_one_sided_and_free_rows():
    """One-sided and absent bounds, QP by QP in one batch, with known optima: min 1/2 x'x - c'x
    (x* = c clipped) subject to x_0 <= 1 (no lower bound), x_1 >= -0.5 (no upper bound); the third QP
    has no finite bound at all. Every solver agrees, and the multipliers have the documented signs."""
    from core.solvers import solve_enumerate
    M, n = 3, 2
    H = np.broadcast_to(np.eye(n), (M, n, n)).copy()
    c = np.array([[2.0, -1.0], [0.5, 3.0], [4.0, -4.0]])
    A = H.copy()
    l = np.array([[-np.inf, -0.5], [-np.inf, -0.5], [-np.inf, -np.inf]])
    h = np.array([[1.0, np.inf], [1.0, np.inf], [np.inf, np.inf]])
    qp = QP(H, -c, A, l, h)
    want = np.array([[1.0, -0.5], [0.5, 3.0], [4.0, -4.0]])
    for sol in (solve_enumerate(qp), solve_exact(qp), solve_gpnn(qp)):
        assert sol.ok.all()
        np.testing.assert_allclose(sol.x, want, rtol=0, atol=1e-8)
    en = solve_enumerate(qp)
    np.testing.assert_allclose(en.y, [[-1.0, 0.5], [0.0, 0.0], [0.0, 0.0]], atol=1e-12)   # upper < 0, lower > 0
    assert en.iterations.dtype == np.int64 and en.iterations.tolist() == [0, 0, 0]      # no iterations: closed form
    assert solve_exact(qp).iterations[0] > 0                # DAQP reports its active-set iterations
    only_free = solve_enumerate(qp.take(slice(2, 3)))          # no finite bound anywhere in the batch
    assert only_free.ok.all() and np.allclose(only_free.x, [[4.0, -4.0]])


@pytest.mark.parametrize("Nu,N", [(1, 1), (2, 3), (3, 5), (4, 4)])
def test_compiled_factor_matches_numpy_factor(Nu, N):
    """kernels.factor (closed forms for N_u <= 2, symmetric eigenproblem beyond) against
    SubSolver.factor, and its Euler step against lambda_max(phi) from a dense eigensolver."""
    from core import kernels
    from core.subqp import SubQP, SubSolver
    from core.solvers import STEP
    if not kernels.HAVE_NUMBA:
        pytest.skip("numba not installed")
    rng = np.random.default_rng(Nu * 10 + N)
    M, q, Q, R = 6, 2 * N, 1e4, 10.0 ** rng.uniform(-1, 3)
    S = rng.normal(size=(M, q, Nu)) * 10.0 ** rng.uniform(-2, 0, size=(M, 1, 1))
    Ct = np.tril(np.ones((Nu, Nu)))
    H, A, Hinv, d, As, theta, phi, step, Z, Pt = kernels.factor(S, Q, R, Ct, STEP)
    H_ref = 2.0 * (Q * np.swapaxes(S, 1, 2) @ S + R * np.eye(Nu))
    A_ref = np.concatenate([np.broadcast_to(Ct, (M, Nu, Nu)), S, np.broadcast_to(np.eye(Nu), (M, Nu, Nu))], 1)
    f, Z_ref, Pt_ref = SubSolver.factor(SubQP(S, H_ref, A_ref, np.zeros((M, 2 * Nu + q)), np.zeros((M, 2 * Nu + q)), Q))
    for got, ref in [(H, H_ref), (A, A_ref), (Hinv, f.Hinv), (d, f.d), (phi, f.phi), (theta, f.theta),
                     (Z, Z_ref), (Pt, Pt_ref), (step, f.step)]:
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    lam = np.linalg.eigvalsh(phi).max(axis=1)
    np.testing.assert_allclose(step[:, 0], STEP / lam, rtol=1e-9)
