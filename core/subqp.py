"""One subsystem's QP batch for a sampling period and its solver over the coordination rounds.

Each robot's QP (37), as NOTES items 4-6 read it: decision du (N_u,) = input increments,
    min ||e_free + S du||^2_Q + ||du||^2_R
    s.t. u_min - u(k-1) <= cumsum(du) <= u_max - u(k-1)     (N_u rows)
         e_min - e_free <= S du <= e_max - e_free            (m N rows)
         du_min <= du <= du_max                              (N_u rows)
Between exchange rounds only e_free changes, so everything else is factored once per step.
Arrays are robot-first (M, ...). StepInfo is what one period cost (core.controller fills it).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import kernels
from .qp import QP
from .solvers import gpnn_factor, gpnn_iterate, solve_exact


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

    def solve(self, efree: np.ndarray, rows=None) -> np.ndarray:
        """Every robot's QP for these free responses efree (one round); the increments (M, N_u). rows: only
        these robots' QPs (int array; efree and the result then have one row per entry), the others' state
        untouched (the topological pass, core.topo).

        A QP not solved as posed (GPNN: within min(max_iter, the rest of its step budget); DAQP: reported
        infeasible) loses its error rows for the rest of the step and is solved again without them (the
        GPNN from y = 0 with a fresh budget); the round's counts go into unsolved and failed."""
        sc = self.sc
        tol = sc.solver_tol
        ix = slice(None) if rows is None else rows
        if self.gpnn:
            ef = efree[:, :, None]
            rho = (self.Pt[ix] @ ef)[:, :, 0]
            phi, step = self.f.phi[ix], self.f.step[ix]
            y, it, res = gpnn_iterate(phi, step, rho, self.ls[ix], self.hs[ix], self.y[ix], tol,
                                      np.minimum(sc.max_iter, self.remaining[ix]))
            self.remaining[ix] -= it
            bad = ~(res <= tol)
            retry = np.flatnonzero(bad & ~self.dropped[ix])
            if len(retry):
                at = retry if rows is None else rows[retry]
                self.dropped[at] = True
                er = self.sub.erows
                self.ls[at, er] = -np.inf
                self.hs[at, er] = np.inf
                self.remaining[at] = self.budget
                y2, it2, res2 = gpnn_iterate(phi[retry], step[retry], rho[retry], self.ls[at], self.hs[at],
                                             np.zeros_like(y[retry]), tol, min(sc.max_iter, self.budget))
                y[retry], res[retry] = y2, res2
                it[retry] += it2
                self.remaining[at] -= it2
            if rows is None:
                self.y = y
            else:
                self.y[rows] = y
            du = (self.Z[ix] @ ef)[:, :, 0] + (self.f.theta[ix] @ y[:, :, None])[:, :, 0]
            ok = res <= tol
        else:
            du, it, res, bad, ok = self._solve_exact(efree, rows)
        self.iterations += int(it.sum())
        self.max_iterations = max(self.max_iterations, int(it.max()))
        self.residual = _worse(self.residual, float(res.max()))     # over all rounds; NaN propagates
        self.unsolved += int(bad.sum())
        self.failed += int((~ok).sum())
        return du

    def _solve_exact(self, efree, rows):
        """solve's DAQP branch: (du, iterations, residual, not solved as posed, solved) of the QPs of rows
        (None: all)."""
        if rows is not None:             # the QPs of the other robots are posed for e_free = 0, then left out
            full = np.zeros((self.sub.S.shape[0], efree.shape[1]))
            full[rows] = efree
            efree = full
        qp = self.sub.qp(efree, self.dropped)
        sol = solve_exact(qp if rows is None else qp.take(rows))
        bad = ~sol.ok
        retry = np.flatnonzero(bad & ~(self.dropped if rows is None else self.dropped[rows]))
        if len(retry):
            at = retry if rows is None else rows[retry]
            self.dropped[at] = True
            again = solve_exact(self.sub.qp(efree, self.dropped).take(at))
            for name in ("x", "y", "residual", "ok"):
                getattr(sol, name)[retry] = getattr(again, name)
            sol.iterations[retry] += again.iterations
        if rows is None:
            self.y = sol.y
        else:
            if self.y is None:
                self.y = np.zeros(self.sub.A.shape[:2])
            self.y[rows] = sol.y
        return sol.x, sol.iterations, sol.residual, bad, sol.ok

    def coordinate(self, csr, c, G, Y0, Wd, Y, rounds: int, exchange: bool, order=None):
        """All rounds in the compiled kernel (GPNN only); returns du, last broadcast, rounds, change.
        order: core.topo.Levels (exchange only): the topological pass first, then the rounds; None: the rounds."""
        sc = self.sc
        seq = order is not None and exchange
        idx = order.order if seq else np.arange(len(c), dtype=np.int64)
        f = self.f
        c_ = np.ascontiguousarray
        self.ls, self.hs = c_(self.ls), c_(self.hs)     # the kernel drops error rows in place
        du, Ynew, nr, change, it_sum, it_max, res, uns, fail = kernels.coordinate(
            csr[0], csr[1], csr[2], c_(c), c_(G), c_(self.Pt), c_(self.Z), c_(f.theta), c_(f.phi),
            c_(f.step[:, 0]), self.ls, self.hs, self.y, c_(Y0), c_(Wd), Y.copy(),
            rounds, exchange, sc.coord_tol, sc.solver_tol, sc.max_iter, self.dropped, self.remaining, self.budget,
            idx, seq)
        self.iterations += int(it_sum)
        self.max_iterations = max(self.max_iterations, int(it_max))
        self.residual = _worse(self.residual, float(res))
        self.unsolved += int(uns)
        self.failed += int(fail)
        return du, Ynew, int(nr), float(change)

    def duals(self):
        """Multipliers in unscaled units (the warm start of the next step)."""
        return self.y * self.f.d if self.gpnn else self.y
