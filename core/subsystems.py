"""The two subsystems' QPs of one sampling period (NOTES, 'One sampling period'), built from the
controller's state: the heading problem (subsystem 1, z1 = theta) and, with its planned omega, the lateral
problem (subsystem 2, xi = [z2, z3]); each as a SubQP (core.subqp) and its free-response map.

Subsystems is the part of core.controller.Controller that poses the problems; Controller.configure sets
the matrices it reads and Controller.step runs the coordination rounds over them.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from . import kernels
from .model import propagate_xi_physical, transform, with_leader
from .qp import relax_chain
from .solvers import STEP, GpnnFactors
from .subqp import SubQP


class Subsystems:
    """The heading and lateral problems of every follower at once (a base of Controller)."""

    # set by Controller.__init__ / configure
    sc: Any
    backend: str
    s: Any
    f: np.ndarray
    Ct: np.ndarray
    C: np.ndarray
    S1: np.ndarray
    H1: np.ndarray
    A1: np.ndarray
    TU: np.ndarray
    steps1: np.ndarray
    w_lo: np.ndarray
    w_hi: np.ndarray
    A2_fixed: np.ndarray
    has_edges: bool
    shifted: bool
    offsets_ext: np.ndarray
    omega_prev: np.ndarray
    u2_prev: np.ndarray
    v_prev: np.ndarray
    fac2: Any
    sparse: Any       # (A, F) as scipy CSR matrices on the topological path (core.topo), else None: dense

    def _hessian(self, S):
        sc = self.sc
        return 2.0 * (sc.Q * (np.swapaxes(S, 1, 2) @ S) + sc.R * np.eye(S.shape[2]))

    def _rows(self, S):
        M, _, Nu = S.shape
        return np.concatenate([np.broadcast_to(self.Ct, (M, Nu, Nu)), S,
                               np.broadcast_to(np.eye(Nu), (M, Nu, Nu))], axis=1)

    def _neigh(self, X):
        """sum_j a_ij X_j for X (M, q)."""
        if self.sparse is not None:
            return self.sparse[0] @ X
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
        e = (sc.F if self.sparse is None else self.sparse[1]) @ (z - zL)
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
