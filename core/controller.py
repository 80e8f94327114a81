"""The distributed NMPC of one sampling period for all followers at once (NOTES, 'One sampling period').

Subsystem 1 (heading z1 = theta) is solved first; its planned omega sequence then fixes the model of
subsystem 2 (xi = [z2, z3]). Neighbours' future inputs or states come from the coordination scheme:
'hold' (Remark 2: previous physical inputs held), 'exchange' (plans broadcast and re-solved, Jacobi,
until consistent) or 'drop' (literal (19): neighbours' inputs ignored).

Each robot's QP (37), as NOTES items 4-6 read it: decision du (N_u,) = input increments,
    min ||e_free + S du||^2_Q + ||du||^2_R
    s.t. u_min - u(k-1) <= cumsum(du) <= u_max - u(k-1)     (N_u rows)
         e_min - e_free <= S du <= e_max - e_free            (m N rows)
         du_min <= du <= du_max                              (N_u rows)
Between exchange rounds only e_free changes, so everything else is factored once per step.
Arrays are robot-first (M, ...).

A QP that cannot be solved as posed (README, 'When a bound cannot be met'): the rows give way in a
fixed priority, increments never, input bounds first (widened to the reachable edge before solving,
qp.relax_chain), error bounds last (dropped for the step when the measured error is already at e_max,
or when the QP is not solved within the step's iteration budget: then re-solved without them, from
y = 0 with a fresh budget, once per robot and step). StepInfo counts every deviation over all rounds.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import kernels, network_kernels
from .cutoff import CutOff, brake, reached
from .model import propagate_xi_physical, scenario_sign, transform, u2_from_v, v_from_u2, with_leader
from .network import Network, links
from .qp import QP, relax_chain
from .solvers import STEP, GpnnFactors, gpnn_factor, gpnn_iterate, solve_exact


@dataclass
class StepInfo:
    """What one period cost, per subsystem [heading, lateral]."""
    rounds: list = field(default_factory=lambda: [0, 0])
    iterations: list = field(default_factory=lambda: [0, 0])      # summed over robots and rounds
    max_iterations: list = field(default_factory=lambda: [0, 0])  # of one robot's QP
    residual: list = field(default_factory=lambda: [0.0, 0.0])    # largest final solver residual
    plan_change: list = field(default_factory=lambda: [0.0, 0.0]) # last exchange round's largest change
    relaxed: list = field(default_factory=lambda: [0, 0])         # QPs whose input bounds were unreachable
    unsolved: list = field(default_factory=lambda: [0, 0])        # QP solves (robot x round) not solved as posed
    relaxed_rows: list = field(default_factory=lambda: [0, 0])    # input-bound rows widened to the reachable edge
    dropped_rows: list = field(default_factory=lambda: [0, 0])    # error-bound rows dropped for the step
    failed: list = field(default_factory=lambda: [0, 0])          # solves whose applied result missed tolerance


@dataclass
class SubQP:
    """One subsystem's QP batch for a step, affine in the free response e_free (M, q)."""
    S: np.ndarray     # (M, q, n) sensitivity of the predicted errors to du
    H: np.ndarray     # (M, n, n) = 2 (Q S'S + R I)
    A: np.ndarray     # (M, m, n) rows [cumsum; S; I]
    l0: np.ndarray    # (M, m) bounds for e_free = 0
    h0: np.ndarray
    Q: float
    dropped: np.ndarray | None = None   # (M,) bool: error rows already dropped (measured error at e_max)

    @property
    def erows(self) -> slice:
        """The rows of the stacked constraints that bound the errors."""
        n = self.H.shape[1]
        return slice(n, n + self.S.shape[1])

    def qp(self, efree: np.ndarray, dropped=None) -> QP:
        """The explicit QP for a given free response (for the exact solver and for tests); the error
        rows of the robots in `dropped` (M,) bool are left out (infinite bounds)."""
        l, h = self.l0.copy(), self.h0.copy()
        l[:, self.erows] -= efree
        h[:, self.erows] -= efree
        if dropped is not None and dropped.any():
            l[dropped, self.erows] = -np.inf
            h[dropped, self.erows] = np.inf
        r = 2.0 * self.Q * (np.swapaxes(self.S, 1, 2) @ efree[:, :, None])[:, :, 0]
        return QP(self.H, r, self.A, l, h)


def _worse(a: float, b: float) -> float:
    """The larger residual, NaN if either is (np.max's rule, without building an array)."""
    return a if a != a or a >= b else b


class SubSolver:
    """Solves a SubQP for successive free responses (exchange rounds), warm-started."""

    def __init__(self, sub: SubQP, sc, y0, factors=None):
        self.sub, self.sc = sub, sc
        self.gpnn = sc.method == "gpnn"
        M = sub.H.shape[0]
        self.dropped = np.zeros(M, dtype=bool) if sub.dropped is None else sub.dropped.copy()
        self.budget = int(sc.max_iter if getattr(sc, "step_budget", None) is None else sc.step_budget)
        self.remaining = np.full(M, self.budget, dtype=np.int64)   # GPNN iterations left this step, per robot
        if self.gpnn:
            f, self.Z, self.Pt = factors if factors is not None else self.factor(sub)
            self.f = f
            self.ls, self.hs = sub.l0 * f.d, sub.h0 * f.d
            self.y = np.zeros_like(self.ls) if y0 is None else y0 / f.d
        else:
            self.y = None
        self.iterations = 0
        self.max_iterations = 0
        self.residual = 0.0
        self.unsolved = 0
        self.failed = 0

    @staticmethod
    def factor(sub: SubQP):
        """GPNN factors, du = Z e_free + theta y, and Pt: rho plus the e-row bound shift (M, m, q)."""
        f = gpnn_factor(sub.H, sub.A)
        Z = -2.0 * sub.Q * (f.Hinv @ np.swapaxes(sub.S, 1, 2))
        Pt = f.As @ Z
        er = sub.erows
        Pt[:, er, :] += f.d[:, er, None] * np.eye(sub.S.shape[1])
        return f, Z, Pt

    def solve(self, efree: np.ndarray) -> np.ndarray:
        """Every robot's QP for these free responses efree (one round); the increments (M, N_u).

        A QP not solved as posed (GPNN: within min(max_iter, the rest of its step budget); DAQP: reported
        infeasible) loses its error rows for the rest of the step and is solved again without them (the
        GPNN from y = 0 with a fresh budget); the round's counts go into unsolved and failed."""
        sc = self.sc
        tol = sc.solver_tol
        if self.gpnn:
            ef = efree[:, :, None]
            rho = (self.Pt @ ef)[:, :, 0]
            phi, step = self.f.phi, self.f.step
            y, it, res = gpnn_iterate(phi, step, rho, self.ls, self.hs, self.y, tol,
                                      np.minimum(sc.max_iter, self.remaining))
            self.remaining -= it
            bad = ~(res <= tol)
            retry = np.flatnonzero(bad & ~self.dropped)
            if len(retry):
                self.dropped[retry] = True
                er = self.sub.erows
                self.ls[retry, er] = -np.inf
                self.hs[retry, er] = np.inf
                self.remaining[retry] = self.budget
                y2, it2, res2 = gpnn_iterate(phi[retry], step[retry], rho[retry], self.ls[retry], self.hs[retry],
                                             np.zeros_like(y[retry]), tol, min(sc.max_iter, self.budget))
                y[retry], res[retry] = y2, res2
                it[retry] += it2
                self.remaining[retry] -= it2
            self.y = y
            du = (self.Z @ ef)[:, :, 0] + (self.f.theta @ y[:, :, None])[:, :, 0]
        else:
            sol = solve_exact(self.sub.qp(efree, self.dropped))
            bad = ~sol.ok
            retry = np.flatnonzero(bad & ~self.dropped)
            if len(retry):
                self.dropped[retry] = True
                again = solve_exact(self.sub.qp(efree, self.dropped).take(retry))
                for name in ("x", "y", "residual", "ok"):
                    getattr(sol, name)[retry] = getattr(again, name)
                sol.iterations[retry] += again.iterations
            du, it, res = sol.x, sol.iterations, sol.residual
            self.y = sol.y
        ok = (res <= tol) if self.gpnn else sol.ok
        self.iterations += int(it.sum())
        self.max_iterations = max(self.max_iterations, int(it.max()))
        self.residual = _worse(self.residual, float(res.max()))     # over all rounds; NaN propagates
        self.unsolved += int(bad.sum())
        self.failed += int((~ok).sum())
        return du

    def coordinate(self, csr, c, G, Y0, Wd, Y, rounds: int, exchange: bool):
        """All rounds in the compiled kernel (GPNN only); returns du, last broadcast, rounds, change."""
        sc = self.sc
        f = self.f
        c_ = np.ascontiguousarray
        self.ls, self.hs = c_(self.ls), c_(self.hs)     # the kernel drops error rows in place
        du, Ynew, nr, change, it_sum, it_max, res, uns, fail = kernels.coordinate(
            csr[0], csr[1], csr[2], c_(c), c_(G), c_(self.Pt), c_(self.Z), c_(f.theta), c_(f.phi),
            c_(f.step[:, 0]), self.ls, self.hs, self.y, c_(Y0), c_(Wd), Y.copy(),
            rounds, exchange, sc.coord_tol, sc.solver_tol, sc.max_iter, self.dropped, self.remaining, self.budget)
        self.iterations += int(it_sum)
        self.max_iterations = max(self.max_iterations, int(it_max))
        self.residual = _worse(self.residual, float(res))
        self.unsolved += int(uns)
        self.failed += int(fail)
        return du, Ynew, int(nr), float(change)

    def duals(self):
        """Multipliers in unscaled units (the warm start of the next step)."""
        return self.y * self.f.d if self.gpnn else self.y


class Controller:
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

    def _hessian(self, S):
        sc = self.sc
        return 2.0 * (sc.Q * (np.swapaxes(S, 1, 2) @ S) + sc.R * np.eye(S.shape[2]))

    def _rows(self, S):
        M, _, Nu = S.shape
        return np.concatenate([np.broadcast_to(self.Ct, (M, Nu, Nu)), S,
                               np.broadcast_to(np.eye(Nu), (M, Nu, Nu))], axis=1)

    def _neigh(self, X):
        """sum_j a_ij X_j for X (M, q)."""
        return self.sc.A @ X if self.has_edges else np.zeros_like(X)

    def _sub(self, S, H, A, lo_abs, hi_abs, u_prev, dmax, erows_on, info, which) -> SubQP:
        lo_in, hi_in = lo_abs, hi_abs
        lo_abs, hi_abs, relaxed = relax_chain(lo_abs, hi_abs, u_prev, -dmax, dmax)
        info.relaxed[which] = int(relaxed.sum())
        if relaxed.any():
            info.relaxed_rows[which] = int(((lo_abs != lo_in) | (hi_abs != hi_in)).sum())
        M, q, Nu = S.shape
        emax = self.sc.e_max if erows_on.all() else np.where(erows_on, self.sc.e_max, np.inf)[:, None]
        l0 = np.empty((M, 2 * Nu + q))
        h0 = np.empty((M, 2 * Nu + q))
        up = u_prev[:, None]
        np.subtract(lo_abs, up, out=l0[:, :Nu])
        np.subtract(hi_abs, up, out=h0[:, :Nu])
        l0[:, Nu:Nu + q] = -emax
        h0[:, Nu:Nu + q] = emax
        l0[:, Nu + q:] = -dmax
        h0[:, Nu + q:] = dmax
        return SubQP(S, H, A, l0, h0, self.sc.Q, ~erows_on)

    def measure(self, poses, leader_pose):
        """Transformed states and consensus errors: z (M, 3), zL (3,), e1 (M,), e2 (M, 2)."""
        sc = self.sc
        P = with_leader(poses, leader_pose)
        if self.shifted:           # frame 'leader_start': the transform in coordinates relative to it
            P[:, :2] -= sc.origin
        Z = transform(P, self.offsets_ext, sc.alpha, self.s)
        z, zL = Z[:-1], Z[-1]
        e = sc.F @ (z - zL)
        return z, zL, e[:, 0], e[:, 1:]

    # -- subsystem 1 ------------------------------------------------------------------------------
    def heading_problem(self, e1, info, omega_L=None):
        """SubQP of the heading subsystem and the free-response map e_free(Om_hat) (M, N).
        omega_L (M,) rad/s: the leader's turn rate as each follower has it (imperfect network); None: the
        scenario's."""
        sc = self.sc
        T = sc.T
        wp = self.omega_prev
        wL = sc.omega_L if omega_L is None else omega_L
        c1 = e1[:, None] + (T * (self.f * wp - sc.B * wL))[:, None] * self.steps1
        sub = self._sub(self.S1, self.H1, self.A1, self.w_lo, self.w_hi, wp, sc.domega_max,
                        np.abs(e1) < sc.e_max, info, 0)
        TU = self.TU

        def efree(Om_hat):
            return c1 - self._neigh(Om_hat) @ TU
        return sub, efree

    # -- subsystem 2 ------------------------------------------------------------------------------
    def lateral_model(self, z, plan):
        """Own xi prediction, exactly affine in du2 given the planned omega (M, N):
        xi(k+p+1) = Xi_free[:, p] + X[:, p] @ du2; also z3 at k..k+N-1 with du2 = 0."""
        sc = self.sc
        M, N, Nu, T = sc.M, sc.N, sc.Nu, sc.T
        a = sc.alpha * self.s * plan
        if self.backend == "numba":
            return kernels.lateral_model(z[:, 1].copy(), z[:, 2].copy(), self.u2_prev, a, plan, T * self.C, T)
        x2, x3 = z[:, 1].copy(), z[:, 2].copy()
        Tu2 = T * self.u2_prev
        Xi_free = np.empty((M, N, 2))
        X = np.empty((M, N, 2, Nu))
        z3_now = np.empty((M, N))
        s2 = np.zeros((M, Nu))
        s3 = np.zeros((M, Nu))
        TC = T * self.C
        for p in range(N):
            z3_now[:, p] = x3
            ap, op = (T * a[:, p])[:, None], (T * plan[:, p])[:, None]
            s2, s3 = s2 + ap * s2 + TC[p], s3 + op * s2 - ap * s3
            ap, op = ap[:, 0], op[:, 0]
            x2, x3 = x2 + Tu2 + ap * x2, x3 + op * x2 - ap * x3
            Xi_free[:, p, 0], Xi_free[:, p, 1] = x2, x3
            X[:, p, 0], X[:, p, 1] = s2, s3
        return Xi_free, X, z3_now

    def lateral_problem(self, z, zL, e2, plan, omega, info, leader_pred=None):
        """Subsystem 2 (xi = [z2, z3]) of every robot with the planned omega: its QPs and free responses.
        leader_pred (M, N, 2): the leader's xi prediction as each follower has it (imperfect network);
        None: from zL."""
        sc = self.sc
        M, N, Nu, T = sc.M, sc.N, sc.Nu, sc.T
        Xi_free, X, z3_now = self.lateral_model(z, plan)
        S2 = self.f[:, None, None] * X.reshape(M, 2 * N, Nu)
        k2 = 1.0 + sc.alpha ** 2
        lo = sc.v_min - k2 * plan[:, :Nu] * z3_now[:, :Nu]
        hi = sc.v_max - k2 * plan[:, :Nu] * z3_now[:, :Nu]
        fac = None
        if self.backend == "numba" and sc.method == "gpnn":
            H2, A2, Hinv, d, As, theta, phi, step, Z, Pt = kernels.factor(S2, sc.Q, sc.R, self.Ct, STEP)
            fac = (GpnnFactors(Hinv, d, phi, theta, As, step), Z, Pt)
        else:
            H2 = self._hessian(S2)
            A2 = self.A2_fixed.copy()
            A2[:, Nu:Nu + 2 * N] = S2
        sub = self._sub(S2, H2, A2, lo, hi, self.u2_prev, sc.dv_max,
                        np.abs(e2).max(axis=1) < sc.e_max, info, 1)
        self.fac2 = fac
        # neighbours' predictions from their held physical inputs, the leader's from its twist (one batch)
        P = (kernels.propagate_xi if self.backend == "numba" else propagate_xi_physical)(
            with_leader(z[:, 1:], zL[1:]), with_leader(self.v_prev, sc.v_L), with_leader(omega, sc.omega_L),
            N, T, sc.alpha, self.s)
        XiL = P[-1]                                                                        # (N, 2)
        Xi_hat = np.repeat(z[:, None, 1:], N, axis=1) if sc.scheme == "drop" else P[:-1]
        XiL_i = XiL[None] if leader_pred is None else leader_pred
        own = (self.f[:, None, None] * Xi_free - sc.B[:, None, None] * XiL_i).reshape(M, 2 * N)

        def efree(Xi_hat_flat):
            return own - self._neigh(Xi_hat_flat)
        return sub, efree, Xi_free.reshape(M, 2 * N), X.reshape(M, 2 * N, Nu), Xi_hat.reshape(M, 2 * N)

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
        if self.backend == "numba" and solver.gpnn:
            if neigh is None:
                return solver.coordinate(self.csr, c, G, Y0, Wd, Y, rounds, exchange)
            return network_kernels.coordinate(solver, neigh, c, G, Y0, Wd, Y, rounds, exchange)
        if neigh is None:
            neigh = self._neigh
        change = 0.0
        for rnd in range(rounds):  # noqa: B007 (the round count is returned)
            du = solver.solve(c - neigh(Y) @ G)
            Ynew = Y0 + (Wd @ du[:, :, None])[:, :, 0]
            if not exchange:
                break
            change = float(np.abs(Ynew - Y).max())
            Y = Ynew
            if change < self.sc.coord_tol:
                break
        return du, Ynew, rnd + 1, change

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
