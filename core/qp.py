"""Batched box-constrained QPs: min 1/2 x'Hx + r'x  s.t.  l <= A x <= h, one per robot.

Shapes: H (M, n, n), r (M, n), A (M, m, n), l and h (M, m); infinite bounds are allowed.
A solution carries its multipliers y (M, m) with the sign convention  H x + r = A' y
(y > 0 where the lower bound is active, y < 0 where the upper one is), so a test can check
optimality itself instead of trusting the solver.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class QP:
    """A batch of M QPs: H (M, n, n), r (M, n), A (M, m, n), bounds l, h (M, m), possibly infinite."""
    H: np.ndarray
    r: np.ndarray
    A: np.ndarray
    l: np.ndarray
    h: np.ndarray

    @property
    def batch(self) -> int:
        """M, the number of QPs in the batch."""
        return self.r.shape[0]

    def take(self, idx) -> QP:
        """The sub-batch of the QPs selected by idx (an index, slice or mask along the batch axis)."""
        return QP(self.H[idx], self.r[idx], self.A[idx], self.l[idx], self.h[idx])


@dataclass
class Solution:
    """Solutions of a QP batch (M QPs, n variables, m constraint rows each)."""
    x: np.ndarray            # (M, n) primal
    y: np.ndarray            # (M, m) multipliers, H x + r = A' y
    iterations: np.ndarray   # (M,) solver iterations (GPNN Euler steps; active-set iterations)
    residual: np.ndarray     # (M,) KKT residual, see kkt_residual
    ok: np.ndarray           # (M,) converged to tolerance


def kkt_residual(qp: QP, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Largest violation of stationarity, primal feasibility, dual sign and complementarity, (M,).

    Complementarity is measured as |min(y_i, Ax_i - l_i)| for y_i > 0 and likewise at the upper bound,
    so every term is zero exactly at a KKT point.
    """
    Ax = np.einsum("bmn,bn->bm", qp.A, x)
    stat = np.abs(np.einsum("bij,bj->bi", qp.H, x) + qp.r - np.einsum("bmn,bm->bn", qp.A, y)).max(axis=1)
    feas = np.maximum(np.maximum(qp.l - Ax, Ax - qp.h), 0.0).max(axis=1)
    with np.errstate(invalid="ignore"):
        gap_lo = np.where(y > 0, np.minimum(y, np.abs(Ax - qp.l)), 0.0)
        gap_hi = np.where(y < 0, np.minimum(-y, np.abs(qp.h - Ax)), 0.0)
    comp = np.nan_to_num(np.maximum(gap_lo, gap_hi), nan=np.inf).max(axis=1)
    return np.maximum(np.maximum(stat, feas), comp)


def objective(qp: QP, x: np.ndarray) -> np.ndarray:
    """1/2 x'Hx + r'x of each QP at x (M, n); (M,)."""
    return 0.5 * np.einsum("bi,bij,bj->b", x, qp.H, x) + np.einsum("bi,bi->b", qp.r, x)


def relax_chain(lo: np.ndarray, hi: np.ndarray, u_prev: np.ndarray, dlo: float, dhi: float):
    """Make input bounds reachable under the increment bounds.

    The constraints u_prev + cumsum(du)[l] in [lo[l], hi[l]], du in [dlo, dhi] (lo, hi: (M, Nu)) are
    feasible iff forward interval propagation never empties. Where it does, the bound is widened just
    enough to touch the reachable interval: the QP then moves the input as far towards its limit as the
    increment limits allow. Returns (lo, hi, relaxed mask (M,)).
    """
    up = u_prev[:, None]
    if ((lo <= up) & (up <= hi)).all():      # du = 0 is feasible: nothing to relax (the usual case)
        return lo, hi, np.zeros(u_prev.shape, dtype=bool)
    lo = lo.copy()
    hi = hi.copy()
    a = u_prev.copy()
    b = u_prev.copy()
    relaxed = np.zeros(u_prev.shape, dtype=bool)
    for l in range(lo.shape[1]):
        a = a + dlo
        b = b + dhi
        below = b < lo[:, l]
        above = a > hi[:, l]
        relaxed |= below | above
        lo[:, l] = np.where(below, b, lo[:, l])
        hi[:, l] = np.where(above, a, hi[:, l])
        a = np.maximum(a, lo[:, l])
        b = np.minimum(b, hi[:, l])
    return lo, hi, relaxed
