"""The distributed NMPC of one sampling period for all followers at once (NOTES, 'One sampling period').

Subsystem 1 (heading z1 = theta) is solved first; its planned omega sequence then fixes the model of
subsystem 2 (xi = [z2, z3]). Neighbours' future inputs or states come from the coordination scheme:
'hold' (Remark 2: previous physical inputs held), 'exchange' (plans broadcast and re-solved, Jacobi,
until consistent) or 'drop' (literal (19): neighbours' inputs ignored).

The problems are posed in core.subsystems (each robot's QP (37), core.subqp.SubQP) and solved by
core.subqp.SubSolver; this module holds the controller's memory and the step loop over the rounds.

A QP that cannot be solved as posed (README, 'When a bound cannot be met'): the rows give way in a
fixed priority, increments never, input bounds first (widened to the reachable edge before solving,
qp.relax_chain), error bounds last (dropped for the step when the measured error is already at e_max,
or when the QP is not solved within the step's iteration budget: then re-solved without them, from
y = 0 with a fresh budget, once per robot and step). StepInfo counts every deviation over all rounds.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix

from . import kernels, network_kernels, topo
from .cutoff import CutOff, brake, reached
from .model import propagate_xi_physical, scenario_sign, transform, u2_from_v, v_from_u2, with_leader
from .network import Network, links
from .subqp import StepInfo, SubSolver
from .subsystems import Subsystems


class Controller(Subsystems):
    """Holds the controller's memory: previous inputs omega(k-1), u2(k-1), v(k-1) and warm starts."""

    def __init__(self, sc, backend: str = "auto"):
        """backend: 'numba' (compiled coordination loop), 'numpy' (the reference) or 'auto'."""
        if backend not in ("auto", "numba", "numpy"):
            raise ValueError(f"backend must be auto, numba or numpy, not {backend!r}")
        if backend == "numba" and not kernels.HAVE_NUMBA:
            raise RuntimeError("numba is not installed")
        self.backend = "numba" if backend == "auto" and kernels.HAVE_NUMBA else backend
        if self.backend == "auto":
            self.backend = "numpy"
        M = sc.M
        self.omega_prev = np.zeros(M)
        self.u2_prev = np.zeros(M)
        self.v_prev = np.zeros(M)
        self.y = [None, None]
        self.net: Network | None = None       # imperfect communication (core.network); None: perfect
        self.cutoff = CutOff(M)               # followers cut off from the leader (core.cutoff)
        self.configure(sc)

    def configure(self, sc) -> None:
        """Take (possibly live-changed) parameters; the horizons and robot count must not change."""
        self.sc = sc
        N, Nu, T, M = sc.N, sc.Nu, sc.T, sc.M
        m = np.arange(N)[:, None]
        l = np.arange(Nu)[None, :]
        self.Lam = np.maximum(m - l + 1, 0).astype(float)      # (N, Nu): steps du_l acts until e(k+m+1)
        self.C = (l <= m).astype(float)                        # (N, Nu): u(k+p) = u(k-1) + C du
        self.Ct = np.tril(np.ones((Nu, Nu)))
        self.C_robots = np.ascontiguousarray(np.broadcast_to(self.C, (M,) + self.C.shape))
        self.U = np.triu(np.ones((N, N)))                      # X @ U = cumsum along the horizon
        self.f = np.diag(sc.F).copy()
        self.S1 = T * self.f[:, None, None] * self.Lam[None]
        self.H1 = self._hessian(self.S1)
        self.A1 = self._rows(self.S1)
        self.s = scenario_sign(sc)      # per phase of a changing scenario (docs/SCENARIO.md)
        self.has_edges = bool(sc.A.any())
        self.shifted = bool(np.any(sc.origin != 0))
        self.csr = kernels.csr(sc.A)
        self.levels = topo.plan_levels(getattr(sc, "order", None), sc.A)   # None: Jacobi rounds only
        # the topological path is for large acyclic graphs: its sums over the links are sparse products
        # (O(links), not O(M^2)); the Jacobi path keeps its dense ones bit for bit
        self.sparse = None if self.levels is None else (csr_matrix(sc.A), csr_matrix(sc.F))
        self.offsets_ext = np.concatenate([sc.offsets, np.zeros((1, 2))])     # the leader's offset is 0
        self.fac1 = None          # heading GPNN factors never change during a run: made once
        self.steps1 = np.arange(1, N + 1, dtype=float)
        self.w_hi = np.full((M, Nu), sc.omega_max)
        self.w_lo = -self.w_hi
        self.TU = T * self.U
        self.I2N = np.eye(2 * N)
        self.A2_fixed = np.zeros((M, 2 * Nu + 2 * N, Nu))
        self.A2_fixed[:, :Nu] = self.Ct
        self.A2_fixed[:, Nu + 2 * N:] = np.eye(Nu)
        src, dst, _ = links(sc.A, sc.B)
        self.reach = reached(src, dst, np.ones(len(src), dtype=bool), M)   # over the phase's graph
        spec = getattr(sc, "network", None)
        if spec is None:
            self.net = None                        # perfect network: today's path, untouched
        elif self.net is None:
            self.net = Network(spec, sc)
        else:
            self.net.configure(spec, sc)

    def step(self, poses: np.ndarray, leader_pose: np.ndarray, measured=None):
        """One period: returns v (M,) m/s, omega (M,) rad/s, StepInfo.

        measured: this state's measure(poses, leader_pose), if the caller has it already."""
        if self.net is not None:
            return self._network_step(poses, leader_pose, measured)
        sc = self.sc
        N = sc.N
        info = StepInfo()
        z, zL, e1, e2 = self.measure(poses, leader_pose) if measured is None else measured
        exchange = sc.scheme == "exchange"
        rounds = sc.max_rounds if exchange else 1
        warm = sc.warm_start

        # subsystem 1: heading
        wp = self.omega_prev
        sub1, efree1 = self.heading_problem(e1, info)
        if sc.method == "gpnn" and self.fac1 is None:
            self.fac1 = SubSolver.factor(sub1)
        solver = SubSolver(sub1, sc, self.y[0] if warm else None, self.fac1)
        held = np.repeat(wp[:, None], N, axis=1)                 # omega(k-1) over the horizon
        Om_hat = np.zeros((sc.M, N)) if sc.scheme == "drop" else held
        _, plan, info.rounds[0], info.plan_change[0] = self._coordinate(
            solver, efree1(np.zeros_like(Om_hat)), self.TU, held, self.C_robots, Om_hat, rounds, exchange)
        self._collect(solver, 0, info)
        omega = plan[:, 0].copy()

        # subsystem 2: xi = [z2, z3] with the planned omega
        sub2, efree2, Xi_free, X, Xi_hat = self.lateral_problem(z, zL, e2, plan, omega, info)
        solver = SubSolver(sub2, sc, self.y[1] if warm else None, self.fac2)
        du2, _, info.rounds[1], info.plan_change[1] = self._coordinate(
            solver, efree2(np.zeros_like(Xi_hat)), self.I2N, Xi_free, X, Xi_hat, rounds, exchange)
        self._collect(solver, 1, info)
        u2 = self.u2_prev + du2[:, 0]
        if self.cutoff.update(self.reach, sc.failed).any():
            u2, omega = self._brake(u2, omega, z[:, 2])
        v = v_from_u2(u2, omega, z[:, 2], sc.alpha)
        self.z3 = z[:, 2]
        self.omega_prev, self.u2_prev, self.v_prev = omega, u2, v
        return v, omega, info

    def _brake(self, u2, omega, z3):
        """The cut-off followers' (self.cutoff.cut) u2 and omega replaced by one period of the stop."""
        sc, cut = self.sc, self.cutoff.cut
        b_u2, b_w = brake(self.u2_prev[cut], self.omega_prev[cut], z3[cut], sc.alpha, sc.dv_max, sc.domega_max)
        u2, omega = u2.copy(), omega.copy()
        u2[cut], omega[cut] = b_u2, b_w
        return u2, omega

    def apply_speeds(self, v: np.ndarray, changed: np.ndarray) -> None:
        """The speeds (M,) m/s actually applied this period (the safety filter's; changed (M,) bool where
        they differ from the plan) become the memory of the next step: u2(k) that its increments start
        from, and the held v(k) of neighbours' predictions. The others keep theirs bit for bit."""
        self.u2_prev = np.where(changed, u2_from_v(v, self.omega_prev, self.z3, self.sc.alpha), self.u2_prev)
        self.v_prev = v
        if self.net is not None:
            self.net.applied(v)         # this period's messages carry the applied speeds

    def _coordinate(self, solver, c, G, Y0, Wd, Y, rounds: int, exchange: bool, neigh=None):
        """The rounds of one subsystem (the numpy reference of kernels.coordinate). Each round every
        robot solves with e_free = c - (sum_j a_ij Y_j) @ G and broadcasts Y0 + Wd du (its plan or
        predicted trajectory); 'exchange' repeats until no broadcast changes by more than the
        tolerance. Returns du (M, N_u), the last broadcast, rounds, last change. neigh: the neighbour
        sum Y -> (M, q) of an imperfect network (Network.neighbours; compiled: core.network_kernels); None:
        sum_j a_ij Y_j."""
        lv = self.levels if exchange else None
        if self.backend == "numba" and solver.gpnn:
            order = () if lv is None else (lv,)      # the Jacobi rounds: called as before
            if neigh is None:
                return solver.coordinate(self.csr, c, G, Y0, Wd, Y, rounds, exchange, *order)
            return network_kernels.coordinate(solver, neigh, c, G, Y0, Wd, Y, rounds, exchange, *order)
        if neigh is None:
            neigh = self._neigh
        change = 0.0
        first = 0
        if lv is not None:        # the topological pass (core.topo), then the rounds check it
            du, Y = topo.level_pass(solver, neigh, c, G, Y0, Wd, Y, lv)
            Ynew, first = Y, 1
        for rnd in range(first, rounds):  # noqa: B007 (the round count is returned)
            du = solver.solve(c - neigh(Y) @ G)
            Ynew = Y0 + (Wd @ du[:, :, None])[:, :, 0]
            if not exchange:
                break
            change = float(np.abs(Ynew - Y).max())
            Y = Ynew
            if change < self.sc.coord_tol:
                break
        return du, Ynew, (rnd + 1) if rounds > first else first, change

    def _collect(self, solver, which, info):
        self.y[which] = solver.duals()
        info.iterations[which] = solver.iterations
        info.max_iterations[which] = solver.max_iterations
        info.residual[which] = solver.residual
        info.unsolved[which] = solver.unsolved
        info.failed[which] = solver.failed
        info.dropped_rows[which] = int(solver.dropped.sum()) * solver.sub.S.shape[1]

    # -- imperfect network (docs/NETWORK.md) ----------------------------------------------------------
    def _propagate(self, xi0, v, omega):
        """propagate_xi_physical on this backend: xi0 (n, 2), v and omega (n,) -> (n, N, 2)."""
        sc = self.sc
        f = kernels.propagate_xi if self.backend == "numba" else propagate_xi_physical
        c_ = np.ascontiguousarray
        return f(c_(xi0, dtype=float), c_(v, dtype=float), c_(omega, dtype=float), sc.N, sc.T, sc.alpha, self.s)

    def _network_step(self, poses, leader_pose, measured):
        """One period as ``step`` over an imperfect network: every robot uses, per neighbour, the latest
        message it has (core.network.Received): fresh (delay 0, delivered this period) exactly as with a
        perfect network; otherwise the sender dead-reckoned from its latest message, predicted over the
        horizon with its latest inputs held ('hold', and 'exchange' for xi) or its last received plan
        ('exchange', heading), fixed over all rounds of the period. The consensus errors are formed from
        these estimates, e_i = sum_j a_ij (z_i - z^_j) + b_i (z_i - z^_L). Coordination rounds run in the
        compiled kernel over the links (core.network_kernels; the numpy loop with backend 'numpy')."""
        sc, net = self.sc, self.net
        assert net is not None
        z, zL, _, _ = self.measure(poses, leader_pose) if measured is None else measured
        got = net.receive(with_leader(poses, leader_pose), with_leader(self.v_prev, sc.v_L),
                          with_leader(self.omega_prev, sc.omega_L))
        src, fresh = net.src, got.fresh
        Ph = got.pose
        if self.shifted:
            Ph[:, :2] -= sc.origin
        Zhat = transform(Ph, self.offsets_ext[src], sc.alpha, self.s)        # (E, 3) the senders as known
        Zhat[fresh] = with_leader(z, zL)[src[fresh]]
        use = net.use                   # None: every sender known; else unknown ones leave the sums
        if use is None:
            return self._network_solve(z, zL, got, net.gather @ Zhat, Zhat)
        saved = self._weights(use[2])
        try:
            return self._network_solve(z, zL, got, use[0] @ Zhat, Zhat)
        finally:
            self.f, self.S1, self.H1, self.A1, self.fac1 = saved

    def _weights(self, f):
        """Take f (M,), the diagonal of F over the links in use, for one step; returns what it replaced."""
        saved = self.f, self.S1, self.H1, self.A1, self.fac1
        self.f = f
        self.S1 = self.sc.T * f[:, None, None] * self.Lam[None]
        self.H1, self.A1, self.fac1 = self._hessian(self.S1), self._rows(self.S1), None
        return saved

    def _network_solve(self, z, zL, got, gz, Zhat):
        """The rest of ``_network_step``: gz (M, 3) = the weighted sum of the senders' transformed states
        as known, over the links in use (Network.use)."""
        sc, net = self.sc, self.net
        assert net is not None
        M, N = sc.M, sc.N
        info = StepInfo()
        src, fresh, fl = net.src, got.fresh, net.follower
        e = self.f[:, None] * z - gz
        e1, e2 = e[:, 0], e[:, 1:]
        exchange = sc.scheme == "exchange"
        drop = sc.scheme == "drop"
        rounds = sc.max_rounds if exchange else 1
        warm = sc.warm_start
        Ef = int(fl.sum())

        # the leader's twist as each pinned follower has it (the last received twist): the current one in a
        # fresh message, else the one its latest message carried; unpinned followers: unused (b_i = 0)
        lead = np.flatnonzero(~fl)
        vL = np.where(fresh[lead], sc.v_L, got.v[lead])
        wL = np.where(fresh[lead], sc.omega_L, got.omega[lead])
        wL_i = np.zeros(M)
        wL_i[net.dst[lead]] = wL

        # subsystem 1: heading; stale neighbours: last plan ('exchange') or latest omega held ('hold')
        sub1, efree1 = self.heading_problem(e1, info, wL_i)
        if sc.method == "gpnn" and self.fac1 is None:
            self.fac1 = SubSolver.factor(sub1)
        solver = SubSolver(sub1, sc, self.y[0] if warm else None, self.fac1)
        held = np.repeat(self.omega_prev[:, None], N, axis=1)
        Om_hat = np.zeros((M, N)) if drop else held
        stale1 = (np.zeros((Ef, N)) if drop else got.plan[fl] if exchange
                  else np.repeat(got.omega[fl][:, None], N, axis=1))
        _, plan, info.rounds[0], info.plan_change[0] = self._coordinate(
            solver, efree1(np.zeros_like(Om_hat)), self.TU, held, self.C_robots, Om_hat, rounds, exchange,
            net.neighbours(stale1))
        self._collect(solver, 0, info)
        omega = plan[:, 0].copy()

        # subsystem 2: the leader and stale neighbours propagated from their estimated xi, inputs held
        XiL = np.zeros((M, N, 2))
        XiL[net.dst[lead]] = self._propagate(Zhat[lead, 1:], vL, wL)
        sub2, efree2, Xi_free, X, Xi_hat = self.lateral_problem(z, zL, e2, plan, omega, info, XiL)
        xi_f = Zhat[fl, 1:]
        stale2 = (np.repeat(xi_f[:, None], N, axis=1) if drop
                  else self._propagate(xi_f, got.v[fl], got.omega[fl])).reshape(Ef, 2 * N)
        solver = SubSolver(sub2, sc, self.y[1] if warm else None, self.fac2)
        du2, _, info.rounds[1], info.plan_change[1] = self._coordinate(
            solver, efree2(np.zeros_like(Xi_hat)), self.I2N, Xi_free, X, Xi_hat, rounds, exchange,
            net.neighbours(stale2))
        self._collect(solver, 1, info)
        u2 = self.u2_prev + du2[:, 0]
        reach = self.reach if net.use is None else reached(src, net.dst, net.known, M)   # all in use: the graph
        if self.cutoff.update(reach, sc.failed).any():
            u2, omega = self._brake(u2, omega, z[:, 2])
            plan = np.where(self.cutoff.cut[:, None], omega[:, None], plan)
        v = v_from_u2(u2, omega, z[:, 2], sc.alpha)
        self.z3 = z[:, 2]
        self.omega_prev, self.u2_prev, self.v_prev = omega, u2, v
        net.send(omega, v, plan, sc.v_L, sc.omega_L)
        return v, omega, info
