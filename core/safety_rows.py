"""The separation rows of one period of core.safety's filter: the part that does not depend on the speeds
(found once per step), the pre-check that drops rows that cannot bind, and the rows at given speeds
(compiled by core.safety_kernels when numba is there). Split from core.safety (issue 21b)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import safety_kernels
from .safety_joint import MARGIN

LEADER = -1           # the leader's robot index in reports (followers are 0..M-1)
OBSTACLE = -2         # the partner of a follower's row against an obstacle (SafetyFilter.constraints)
CUSHION = 1e-7       # m: room for rounding in SafetyFilter's pruning of rows that cannot bind (_Near.within)


@dataclass
class _Near:
    """One period's rows that do not depend on the speeds (SafetyFilter.near): followers M, arcs g (M, 2),
    centres now (M + 1, 2) (the leader last), the leader's next centre (2,), robot pairs i < j (n,) with
    their bounds D (n,) m (None until within, see dmin), and follower ii (k,) against obstacle centres c (k, 2)
    with bounds Do (k,) m."""
    M: int
    g: np.ndarray
    p_now: np.ndarray
    lead: np.ndarray
    i: np.ndarray
    j: np.ndarray
    D: np.ndarray | None
    ii: np.ndarray
    c: np.ndarray
    Do: np.ndarray
    dmin: float = 0.0     # with D None (SafetyFilter.near, lazy): D = dmin + keep (|p_now_i - p_now_j| - dmin),
    keep: float = 1.0     # found by within

    def within(self, poses, v_hat, width) -> _Near:
        """The rows that can ask for a change at some speeds v_hat + d, |d_i| <= width_i (M,) m/s; the others
        are left out (exactly: at any such d their row holds with room to spare, so the joint solve never
        takes them into its working set). The row linearised at v_hat + d has the shortfall
        D - n_d . diff, diff = p_hat_i - p_hat_j at the plan, with n_d the unit vector of diff + e,
        |e| <= E = |g_i| width_i + |g_j| width_j, so n_d . diff >= sqrt(|diff|^2 - E^2); and |a_i d_i + a_j d_j|
        <= E. A row is dropped when sqrt(|diff|^2 - E^2) > D + E + MARGIN (+ CUSHION for rounding)."""
        M, g, i, j, ii = self.M, self.g, self.i, self.j, self.ii
        ph = poses[:, :2] + v_hat[:, None] * g
        reach = np.hypot(g[:, 0], g[:, 1]) * width
        ph = np.vstack([ph, self.lead])
        rl = np.r_[reach, 0.0]                      # the leader keeps its course
        if self.D is None:          # near(lazy=True): the bounds D and this check in one compiled pass
            i, j, D = safety_kernels.pairs_within(i, j, self.p_now, ph, rl, self.dmin, self.keep, MARGIN, CUSHION)
            keep = slice(None)
        else:
            d = ph[i] - ph[j]
            E = rl[i] + rl[j]
            keep = d[:, 0] ** 2 + d[:, 1] ** 2 <= (self.D + E + MARGIN + CUSHION) ** 2 + E ** 2
            D = self.D
        do = ph[ii] - self.c
        Eo = rl[ii]
        keep_o = do[:, 0] ** 2 + do[:, 1] ** 2 <= (self.Do + Eo + MARGIN + CUSHION) ** 2 + Eo ** 2
        return _Near(M, g, self.p_now, self.lead, i[keep], j[keep], D[keep], ii[keep_o], self.c[keep_o],
                     self.Do[keep_o])

    def rows_at(self, poses, v):
        """The rows (i, j, ai, aj, short) of SafetyFilter.constraints linearised at the speeds v (M,) m/s."""
        M, g, i, j, ii = self.M, self.g, self.i, self.j, self.ii
        if safety_kernels.rows is not None and len(i) + len(ii):     # compiled: the same operations per row
            return safety_kernels.rows(poses, np.asarray(v, float), g, self.p_now, self.lead, i, j, self.D, ii,
                                       self.c, self.Do)
        p_hat = np.empty_like(self.p_now)
        p_hat[:M] = poses[:, :2] + v[:, None] * g
        p_hat[M] = self.lead
        ri, rj, ai, aj, b = [], [], [], [], []
        if len(i):
            diff = p_hat[i] - p_hat[j]
            s0 = np.hypot(diff[:, 0], diff[:, 1])
            nrm = _unit(diff, self.p_now[i] - self.p_now[j])
            both = j < M                            # i < j, so only j can be the leader
            ri.append(i)
            rj.append(np.where(both, j, LEADER))
            ai.append(np.einsum("ij,ij->i", nrm, g[i]))
            aj.append(np.where(both, -np.einsum("ij,ij->i", nrm, g[np.minimum(j, M - 1)]), 0.0))
            b.append(self.D - s0)
        if len(ii):
            diff = p_hat[ii] - self.c
            nrm = _unit(diff, self.p_now[ii] - self.c)
            ri.append(ii)
            rj.append(np.full(len(ii), OBSTACLE))
            ai.append(np.einsum("ij,ij->i", nrm, g[ii]))
            aj.append(np.zeros(len(ii)))
            b.append(self.Do - np.hypot(diff[:, 0], diff[:, 1]))
        if not ri:
            z = np.zeros(0)
            e = np.zeros(0, dtype=np.intp)
            return e, e, z, z, z
        return (np.concatenate(ri).astype(np.intp), np.concatenate(rj).astype(np.intp), np.concatenate(ai),
                np.concatenate(aj), np.concatenate(b))


def _unit(d: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Rows of d (n, 2) normalised; where d is zero, fallback's direction (then the x axis)."""
    n = np.hypot(d[:, 0], d[:, 1])
    if (n > 1e-12).all():                  # the usual case: the same numbers without the fallbacks' passes
        return d / n[:, None]
    d = np.where((n > 1e-12)[:, None], d, fallback)
    n = np.hypot(d[:, 0], d[:, 1])
    d = np.where((n > 1e-12)[:, None], d, np.array([1.0, 0.0]))
    return d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)[:, None]
