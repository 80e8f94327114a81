"""The distributed NMPC of one sampling period for all followers at once (NOTES, 'One sampling period').

Subsystem 1 (heading z1 = theta) is solved first; its planned omega sequence then fixes the model of
subsystem 2 (xi = [z2, z3]). Neighbours' future inputs or states come from the coordination scheme:
'hold' (Remark 2: previous physical inputs held), 'exchange' (plans broadcast and re-solved, Jacobi,
until consistent) or 'drop' (literal (19): neighbours' inputs ignored).

Per robot: decision variable du (N_u,), constraint rows [cumsum(du) (N_u); S du (m N); du (N_u)].
Arrays are robot-first (M, ...).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .model import common_sign, propagate_xi_physical, transform, v_from_u2
from .qp import QP, relax_chain
from .solvers import gpnn_factor, gpnn_solve, solve_exact


@dataclass
class StepInfo:
    """What one period cost: per subsystem [heading, lateral]."""
    rounds: list = field(default_factory=lambda: [0, 0])
    iterations: list = field(default_factory=lambda: [0, 0])      # summed over robots and rounds
    max_iterations: list = field(default_factory=lambda: [0, 0])  # of one robot's QP
    residual: list = field(default_factory=lambda: [0.0, 0.0])    # largest final solver residual
    plan_change: list = field(default_factory=lambda: [0.0, 0.0]) # last exchange round's largest change
    relaxed: list = field(default_factory=lambda: [0, 0])         # QPs whose input bounds were unreachable
    unsolved: list = field(default_factory=lambda: [0, 0])        # QPs not solved to tolerance


class Controller:
    """Holds the controller's memory: previous inputs omega(k-1), u2(k-1), v(k-1) and warm starts."""

    def __init__(self, sc):
        M = sc.M
        self.omega_prev = np.zeros(M)
        self.u2_prev = np.zeros(M)
        self.v_prev = np.zeros(M)
        self.y = [None, None]
        self.configure(sc)

    def configure(self, sc) -> None:
        """Take (possibly live-changed) parameters; the horizons and robot count must not change."""
        self.sc = sc
        N, Nu, T = sc.N, sc.Nu, sc.T
        m = np.arange(N)[:, None]
        l = np.arange(Nu)[None, :]
        self.Lam = np.maximum(m - l + 1, 0).astype(float)      # (N, Nu): steps du_l acts until e(k+m+1)
        self.C = (l <= m).astype(float)                        # (N, Nu): u(k+p) = u(k-1) + C du
        self.Ct = np.tril(np.ones((Nu, Nu)))
        self.f = np.diag(sc.F).copy()
        M = sc.M
        S1 = T * self.f[:, None, None] * self.Lam[None]
        self.S1 = S1
        self.H1 = 2.0 * (sc.Q * np.einsum("bni,bnj->bij", S1, S1) + sc.R * np.eye(Nu))
        self.A1 = self._rows(S1)
        self.fac1 = gpnn_factor(self.H1, self.A1) if sc.method == "gpnn" else None
        self.s = common_sign(sc.omega_L)
        self.has_edges = bool(sc.A.any())

    def _rows(self, S):
        M, _, Nu = S.shape
        return np.concatenate([np.broadcast_to(self.Ct, (M, Nu, Nu)), S,
                               np.broadcast_to(np.eye(Nu), (M, Nu, Nu))], axis=1)

    def _neigh(self, X):
        """sum_j a_ij X_j for X (M, ...)."""
        if not self.has_edges:
            return np.zeros_like(X)
        return np.tensordot(self.sc.A, X, axes=(1, 0))

    def _solve(self, sub, fac, H, A, r, l, h, info):
        sc = self.sc
        y0 = self.y[sub] if sc.warm_start else None
        if sc.method == "gpnn":
            x, y, it, res = gpnn_solve(fac, r, l, h, y0, sc.solver_tol, sc.max_iter)
            ok = res <= sc.solver_tol
        else:
            sol = solve_exact(QP(H, r, A, l, h))
            x, y, it, res, ok = sol.x, sol.y, sol.iterations, sol.residual, sol.ok
        self.y[sub] = y
        info.iterations[sub] += int(it.sum())
        info.max_iterations[sub] = max(info.max_iterations[sub], int(it.max()))
        info.residual[sub] = float(res.max())
        info.unsolved[sub] = int((~ok).sum())
        return x

    def _bounds(self, lo_abs, hi_abs, u_prev, dmax, efree, erows_on, sub, info):
        lo_abs, hi_abs, relaxed = relax_chain(lo_abs, hi_abs, u_prev, -dmax, dmax)
        info.relaxed[sub] = int(relaxed.sum())
        emax = np.where(erows_on, self.sc.e_max, np.inf)[:, None]
        Nu = lo_abs.shape[1]
        l = np.concatenate([lo_abs - u_prev[:, None], -emax - efree, np.full((len(u_prev), Nu), -dmax)], axis=1)
        h = np.concatenate([hi_abs - u_prev[:, None], emax - efree, np.full((len(u_prev), Nu), dmax)], axis=1)
        return l, h

    def measure(self, poses, leader_pose):
        """Transformed states and consensus errors: z (M, 3), zL (3,), e1 (M,), e2 (M, 2)."""
        sc = self.sc
        z = transform(poses, sc.offsets, sc.alpha, self.s)
        zL = transform(leader_pose, np.zeros(2), sc.alpha, self.s)
        e1 = sc.F @ (z[:, 0] - zL[0])
        e2 = sc.F @ (z[:, 1:] - zL[1:])
        return z, zL, e1, e2

    def step(self, poses: np.ndarray, leader_pose: np.ndarray):
        """One period: returns v (M,) m/s, omega (M,) rad/s, StepInfo."""
        sc = self.sc
        N, Nu, T, Q = sc.N, sc.Nu, sc.T, sc.Q
        info = StepInfo()
        z, zL, e1, e2 = self.measure(poses, leader_pose)
        exchange = sc.scheme == "exchange"
        rounds = sc.max_rounds if exchange else 1
        M = sc.M

        # ---- subsystem 1: heading -------------------------------------------------------------
        wp = self.omega_prev
        base = T * (self.f * wp - sc.B * sc.omega_L)                     # (M,)
        Om_hat = np.zeros((M, N)) if sc.scheme == "drop" else np.repeat(wp[:, None], N, axis=1)
        lo = np.full((M, Nu), -sc.omega_max)
        hi = np.full((M, Nu), sc.omega_max)
        on1 = np.abs(e1) < sc.e_max
        for rnd in range(rounds):
            efree = e1[:, None] + np.cumsum(base[:, None] - T * self._neigh(Om_hat), axis=1)
            r = 2.0 * Q * np.einsum("bnl,bn->bl", self.S1, efree)
            l, h = self._bounds(lo, hi, wp, sc.domega_max, efree, on1, 0, info)
            du = self._solve(0, self.fac1, self.H1, self.A1, r, l, h, info)
            plan = wp[:, None] + du @ self.C.T                              # (M, N)
            info.rounds[0] = rnd + 1
            if exchange:
                change = float(np.abs(plan - Om_hat).max())
                info.plan_change[0] = change
                Om_hat = plan
                if change < sc.coord_tol:
                    break
        omega = plan[:, 0].copy()

        # ---- subsystem 2: xi = [z2, z3] with the planned omega -----------------------------------
        a = sc.alpha * self.s * plan                                         # (M, N)
        xi = z[:, 1:].copy()
        u2p = self.u2_prev
        Xi_free = np.empty((M, N, 2))
        X = np.empty((M, N, 2, Nu))
        z3_now = np.empty((M, N))
        Xs = np.zeros((M, 2, Nu))
        for p in range(N):
            z3_now[:, p] = xi[:, 1]
            ap, op = a[:, p], plan[:, p]
            xi = np.stack([xi[:, 0] + T * (u2p + ap * xi[:, 0]),
                           xi[:, 1] + T * (op * xi[:, 0] - ap * xi[:, 1])], axis=1)
            Xs = np.stack([Xs[:, 0] + T * (ap[:, None] * Xs[:, 0] + self.C[p]),
                           Xs[:, 1] + T * (op[:, None] * Xs[:, 0] - ap[:, None] * Xs[:, 1])], axis=1)
            Xi_free[:, p] = xi
            X[:, p] = Xs
        S2 = self.f[:, None, None] * X.reshape(M, 2 * N, Nu)
        H2 = 2.0 * (Q * np.einsum("bni,bnj->bij", S2, S2) + sc.R * np.eye(Nu))
        A2 = self._rows(S2)
        fac2 = gpnn_factor(H2, A2) if sc.method == "gpnn" else None
        XiL = propagate_xi_physical(zL[1:], sc.v_L, sc.omega_L, N, T, sc.alpha, self.s)    # (N, 2)
        if sc.scheme == "drop":
            Xi_hat = np.repeat(z[:, None, 1:], N, axis=1)
        else:
            Xi_hat = propagate_xi_physical(z[:, 1:], self.v_prev, omega, N, T, sc.alpha, self.s)
        k2 = 1.0 + sc.alpha ** 2
        lo = sc.v_min - k2 * plan[:, :Nu] * z3_now[:, :Nu]
        hi = sc.v_max - k2 * plan[:, :Nu] * z3_now[:, :Nu]
        on2 = np.abs(e2).max(axis=1) < sc.e_max
        own = self.f[:, None, None] * Xi_free - sc.B[:, None, None] * XiL[None]
        for rnd in range(rounds):
            efree = (own - self._neigh(Xi_hat)).reshape(M, 2 * N)
            r = 2.0 * Q * np.einsum("bnl,bn->bl", S2, efree)
            l, h = self._bounds(lo, hi, u2p, sc.dv_max, efree, on2, 1, info)
            du2 = self._solve(1, fac2, H2, A2, r, l, h, info)
            info.rounds[1] = rnd + 1
            if exchange:
                pred = Xi_free + np.einsum("bncl,bl->bnc", X, du2)
                change = float(np.abs(pred - Xi_hat).max())
                info.plan_change[1] = change
                Xi_hat = pred
                if change < sc.coord_tol:
                    break
        u2 = u2p + du2[:, 0]
        v = v_from_u2(u2, omega, z[:, 2], sc.alpha)
        self.omega_prev, self.u2_prev, self.v_prev = omega, u2, v
        return v, omega, info
