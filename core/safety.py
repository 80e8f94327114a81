"""Robots with a body: contacts measured over a run, and avoided by a sampled-data safety filter.

Every robot (the leader too) is a disc of radius r (m); obstacles are static discs. Two robots are in
contact when their centres are closer than 2 r, a robot touches an obstacle when its centre is closer
than the obstacle's radius + r (docs/SAFETY.md).

The filter (why this one: docs/SAFETY.md) runs after the NMPC each period. It keeps every follower's
planned turn rate, so its next position is linear in its speed, p_i(k+1) = p_i + v_i g_i (the exact arc);
for each robot or obstacle j near i it requires, as a half-plane with the normal n taken at the predicted
unfiltered positions,
    n . (p_i(k+1) - p_j(k+1)) >= D_ij = d_min + (1 - gamma) (d_ij(k) - d_min),
which implies ||p_i(k+1) - p_j(k+1)|| >= D_ij. By default (solve 'joint') the followers whose rows bind
together solve one QP per cluster with each pair's whole shortfall in its row (core.safety_joint). With
solve 'each', two followers share the shortfall 50/50, a follower takes all of it against the leader (which
does not avoid) and obstacles, and robot i solves its own QP, in x = [dv, s] (dv = v - v_hat
m/s, s >= 0 slack in m/s of speed equivalent, T s metres):
    min dv^2 + s^2 + rho s   s.t.  (n . g_k) dv + T s >= share_k (D_k - n . (p_hat_i - p_hat_k))   for each k
                                  v_min <= v_hat + dv <= v_max,  |u2 - u2(k-1)| <= dv_max,  s >= 0
A follower none of whose rows asks for more than its plan keeps the plan exactly. The input limits never
give way; a separation that cannot be met uses slack, which is counted.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from . import kernels, safety_joint, safety_kernels
from .model import unicycle_step
from .qp import QP, kkt_residual
from .safety_joint import joint_dv
from .safety_rows import LEADER, OBSTACLE, _Near
from .solvers import STEP, gpnn_factor, gpnn_solve, solve_exact

SLACK_WEIGHT = 100.0  # rho: slack s (m/s) costs rho s^2 against dv^2; larger makes the GPNN crawl (rows turn parallel)
LINEARISATIONS = 3    # passes of the joint filter, each linearising the rows at the last pass's speeds
LIMIT_TOL = 1e-6      # m/s: a plan this close to v_max or v_min sits at the limit
SETTLED = 1e-9        # m/s: a pass that moves no speed by more than this ends the passes


@dataclass(frozen=True)
class SafetySpec:
    """Bodies and obstacles: radius r (m) of every robot, avoid, gamma, obstacle centres (K, 2) and radii (K,) m."""
    radius: float
    avoid: bool = True
    gamma: float = 1.0
    solve: str = "joint"        # "joint": one QP per cluster (core.safety_joint); "each": one per robot
    centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def from_preset(cls, s) -> SafetySpec | None:
        """The arrays of a preset's 'safety' section (None: no section)."""
        if s is None:
            return None
        return cls(radius=float(s.radius), avoid=bool(s.avoid), gamma=float(s.gamma), solve=str(s.solve),
                   centers=np.array([o.center for o in s.obstacles], dtype=float).reshape(-1, 2),
                   radii=np.array([o.radius for o in s.obstacles], dtype=float))


def robot_name(i: int, M: int) -> str:
    """'R3' for follower index 2, 'the leader' for index M (or LEADER)."""
    return "the leader" if i in (M, LEADER) else f"R{i + 1}"


# ---------------------------------------------------------------- measuring contacts

@dataclass
class Contacts:
    """Contacts of a run. Robot indices 0..M-1 are followers, M the leader; obstacles 0..K-1.

    pair_distance (n,) m: the smallest centre distance of any two robots at each sample;
    clearance (n,) m: the smallest centre distance - obstacle radius - r (inf without obstacles);
    pairs: {(i, j): first sample} of every robot pair ever in contact (i < j);
    hits: {(i, obstacle): first sample} of every robot that touched an obstacle."""
    t: np.ndarray
    radius: float
    pair_distance: np.ndarray
    clearance: np.ndarray
    pairs: dict
    hits: dict
    M: int

    @property
    def first_contact(self) -> tuple[float, str] | None:
        """(time s, words) of the first contact of any kind, or None."""
        events = [(k, f"{robot_name(i, self.M)} and {robot_name(j, self.M)} touch") for (i, j), k in self.pairs.items()]
        events += [(k, f"{robot_name(i, self.M)} touches obstacle {o + 1}") for (i, o), k in self.hits.items()]
        if not events:
            return None
        k, words = min(events)
        return float(self.t[k]), words

    def summary(self, obstacles: bool) -> dict:
        """summary.json's 'safety' block (radius None without a safety section)."""
        first = self.first_contact
        return {
            "radius": self.radius or None,
            "min_pair_distance": _finite_or_none(self.pair_distance.min(initial=np.inf)),
            "min_obstacle_clearance": _finite_or_none(self.clearance.min(initial=np.inf)) if obstacles else None,
            "collisions": len(self.pairs),
            "obstacle_hits": len(self.hits),
            "first_contact_t": None if first is None else first[0],
            "first_contact": None if first is None else first[1],
            "text": self.text(),
        }

    def text(self) -> str:
        """The contacts in words: 'R2 and the leader touch at 0.20 s (3 pairs in contact, ...)'."""
        first = self.first_contact
        d = self.pair_distance.min(initial=np.inf)
        closest = f"closest approach {d:.3f} m between centres" if np.isfinite(d) else "one robot"
        if self.radius <= 0:
            return f"bodies: none set ({closest})"
        if first is None:
            c = self.clearance.min(initial=np.inf)
            obs = f", {c:+.2g} m clear of the obstacles" if np.isfinite(c) else ""
            return f"no contact (radius {self.radius:g} m; {closest}{obs})"
        return (f"CONTACT: {first[1]} at {first[0]:.2f} s; {_count(len(self.pairs), 'robot pair')} and "
                f"{_count(len(self.hits), 'robot-obstacle pair')} in contact over the run ({closest})")


def _count(n: int, what: str) -> str:
    return f"{n} {what}{'' if n == 1 else 's'}"


def _finite_or_none(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def positions(poses: np.ndarray, leader: np.ndarray) -> np.ndarray:
    """Followers' and the leader's centres (..., M + 1, 2), the leader last."""
    return np.concatenate([poses[..., :2], leader[..., None, :2]], axis=-2)


def contacts(t: np.ndarray, poses: np.ndarray, leader: np.ndarray, spec: SafetySpec | None) -> Contacts:
    """Contacts over samples: poses (n, M, 3), leader (n, 3), t (n,) s. Without a spec only the
    distances are measured (radius 0). A KD-tree per sample: the cost grows as M log M, not M^2."""
    P = positions(poses, leader)
    n, M1 = P.shape[0], P.shape[1]
    r = 0.0 if spec is None else spec.radius
    pair_d = np.full(n, np.inf)
    clear = np.full(n, np.inf)
    pairs: dict = {}
    hits: dict = {}
    finite = np.isfinite(P).all(axis=(1, 2))
    for k in np.flatnonzero(finite):      # samples, not robots: one tree query each
        tree = cKDTree(P[k])
        if M1 > 1:
            d, _ = tree.query(P[k], k=2)
            pair_d[k] = d[:, 1].min()
        if r > 0 and pair_d[k] < 2 * r:
            for i, j in tree.query_pairs(2 * r, output_type="ndarray"):
                if np.hypot(*(P[k, i] - P[k, j])) < 2 * r:
                    pairs.setdefault((int(min(i, j)), int(max(i, j))), int(k))
    if spec is not None and len(spec.radii):
        C = P[:, :, None, :] - spec.centers[None, None]             # (n, M+1, K, 2)
        gap = np.hypot(C[..., 0], C[..., 1]) - spec.radii - r        # robots x obstacles: linear in M
        clear = np.where(finite, np.nan_to_num(gap, nan=np.inf).min(axis=(1, 2)), np.inf)
        ks, ii, oo = np.nonzero(gap < 0)
        for k, i, o in zip(ks, ii, oo, strict=True):
            hits.setdefault((int(i), int(o)), int(k))
    return Contacts(t=np.asarray(t, float), radius=r, pair_distance=pair_d, clearance=clear, pairs=pairs,
                    hits=hits, M=M1 - 1)


# design checks before a run: core.safety_report.design_warnings


# ---------------------------------------------------------------- the filter

@dataclass
class FilterInfo:
    """What one period's filter did: followers whose speed changed (M,) bool (None: none), separation rows
    posed, the largest slack used (m), GPNN iterations (summed) and the largest KKT residual of its QPs."""
    changed: np.ndarray | None = None
    rows: int = 0
    slack: float = 0.0
    iterations: int = 0
    residual: float = 0.0
    slacked: np.ndarray | None = None    # (M,) bool: followers of a cluster that needed slack (joint QP)
    plan_limited: np.ndarray | None = None   # (M,) bool: of those, the ones whose plan sat at a speed limit
    clusters: int = 0                    # joint QPs solved (core.safety_joint)


def _arc(poses: np.ndarray, omega: np.ndarray, T: float) -> np.ndarray:
    """g (M, 2): the next position is p + v g under a constant turn rate omega (the exact arc)."""
    return unicycle_step(poses, 1.0, omega, T)[:, :2] - poses[:, :2]


class SafetyFilter:
    """The per-follower safety QPs of one period, batched over the followers that need one."""

    def __init__(self, sc):
        self.sc = sc
        self.spec: SafetySpec = sc.safety

    def candidates(self, P: np.ndarray, reach: float) -> np.ndarray:
        """Robot pairs (n, 2), i < j, whose centres are within reach of each other (a KD-tree)."""
        if len(P) < 2:
            return np.zeros((0, 2), dtype=np.intp)
        return cKDTree(P).query_pairs(reach, output_type="ndarray")

    def rows(self, poses, leader, v_hat, omega):
        """The separation rows: robot (n,), coefficient a = n.g (n,), bound b (n,) in m, as a dv + T s >= b:
        each pair's shortfall split (half each for two followers, all of it against the leader or an obstacle)."""
        i, j, ai, aj, short = self.constraints(poses, leader, v_hat, omega)
        pair, both, obst = j != OBSTACLE, j >= 0, j == OBSTACLE
        share = np.where(both[pair], 0.5, 1.0)
        return (np.concatenate([i[pair], j[both], i[obst]]), np.concatenate([ai[pair], aj[both], ai[obst]]),
                np.concatenate([share * short[pair], 0.5 * short[both], short[obst]]))

    def constraints(self, poses, leader, v_hat, omega, vb: float | None = None):
        """The separation conditions of this period, whole: ai dv_i + aj dv_j >= short for follower i and
        robot j (j = LEADER or OBSTACLE: aj = 0), with the shortfall short = D - n.(p_hat_i - p_hat_j)
        in m. Arrays (n,): i, j (intp), ai, aj (m per m/s), short (m); robot pairs first (i < j), then obstacles.
        vb: the fastest any robot can move this period, m/s (None: the plan changed by at most dv_max)."""
        if vb is None:
            vb = max(abs(self.sc.v_L), float(np.abs(v_hat).max(initial=0.0)) + self.sc.dv_max)
        return self.near(poses, leader, omega, vb).rows_at(poses, v_hat)

    def near(self, poses, leader, omega, vb: float, lazy: bool = False) -> _Near:
        """The part of this period's rows that does not depend on the speeds: the pairs and obstacles
        within reach (a KD-tree), their bounds D and the arcs g. vb m/s: the fastest any robot can move.
        lazy: the pairs' D are left to _Near.within's compiled pass (when numba is there)."""
        sc, spec = self.sc, self.spec
        T, M, r = sc.T, sc.M, spec.radius
        g = _arc(poses, omega, T)
        p_now = positions(poses, leader)
        lead = unicycle_step(leader, sc.v_L, sc.omega_L, T)[:2]
        travel = 2.0 * T * vb / spec.gamma       # beyond this gap no row can bind this period
        pr = self.candidates(p_now, 2 * r + travel)
        e = np.zeros(0, dtype=np.intp)
        i, j = (pr[:, 0], pr[:, 1]) if len(pr) else (e, e)
        dmin = 2 * r
        lazy = lazy and safety_kernels.pairs_within is not None
        D = None if lazy else dmin + (1 - spec.gamma) * (np.hypot(*(p_now[i] - p_now[j]).T) - dmin)
        ii, oo = e, e
        if len(spec.radii):
            gap = np.hypot(*(poses[:, None, :2] - spec.centers[None]).transpose(2, 0, 1)) - spec.radii - r
            ii, oo = np.nonzero(gap < travel)
        c = spec.centers[oo]
        touch = spec.radii[oo] + r
        Do = touch + (1 - spec.gamma) * (np.hypot(*(p_now[ii] - c).T) - touch)
        return _Near(M, g, p_now, lead, i, j, D, ii, c, Do, dmin, 1 - spec.gamma)

    def qp(self, slot, a, b, lo, hi, slack: bool) -> QP:
        """The batch of safety QPs (one per robot in lo/hi (n,), dv's bounds) from the separation rows
        a dv (+ T s) >= b (slot (r,), sorted: which QP). x = [dv] (hard), or [dv, s] with slack s >= 0
        weighted SLACK_WEIGHT."""
        T = self.sc.T
        count = np.bincount(slot, minlength=len(lo))
        pos = np.arange(len(slot)) - np.repeat(np.cumsum(count) - count, count)
        n, K = len(lo), int(pos.max(initial=-1)) + 1
        nv = 2 if slack else 1
        A = np.zeros((n, K + nv, nv))     # unused rows stay zero: inert in the GPNN, ignored by DAQP
        l = np.full((n, K + nv), -np.inf)
        h = np.full((n, K + nv), np.inf)
        A[slot, pos, 0] = a
        l[slot, pos] = b
        A[:, K, 0] = 1.0                  # the limits on dv
        l[:, K], h[:, K] = lo, hi
        H = np.broadcast_to(2.0 * np.eye(nv), (n, nv, nv)).copy()
        if slack:
            A[slot, pos, 1] = T
            A[:, K + 1, 1] = 1.0          # s >= 0
            l[:, K + 1] = 0.0
            H[:, 1, 1] = 2.0 * SLACK_WEIGHT
        return QP(H, np.zeros((n, nv)), A, l, h)

    def _solve(self, qp: QP, info: FilterInfo) -> np.ndarray:
        sc = self.sc
        if sc.method == "gpnn":
            # the joint QPs (more than one variable besides a slack) run compiled: numpy's per-iteration
            # overhead would cost more than the network
            fast = kernels.gpnn_batch if kernels.HAVE_NUMBA and self.spec.solve == "joint" else None
            x, y, it, _ = gpnn_solve(gpnn_factor(qp.H, qp.A), qp.r, qp.l, qp.h, None, sc.solver_tol, sc.max_iter,
                                     iterate=fast)
            info.iterations += int(it.sum())
        else:
            sol = solve_exact(qp)
            x, y = sol.x, sol.y
        info.residual = max(info.residual, float(kkt_residual(qp, x, y).max(initial=0.0)))
        return x

    def _compiled(self, info: FilterInfo):
        """solve_clusters' compiled twin with the GPNN (core.safety_kernels.clusters), counting into info;
        None (the numpy reference) without numba or with the solver method 'exact'."""
        sc = self.sc
        if sc.method != "gpnn" or safety_kernels.clusters is None:
            return None

        def clusters(M, i, j, ai, aj, b, lo, hi):
            dv, s, lab, size, it, res = safety_kernels.clusters(
                M, i, j, ai, aj, b, lo, hi, safety_joint.SLACK_WEIGHT, safety_joint.SLACK_PRICE, STEP, sc.solver_tol,
                sc.max_iter)
            info.iterations += int(it)
            info.residual = max(info.residual, float(res))
            return dv, s, lab, size
        return clusters

    def filter(self, poses, leader, v_hat, omega, v_prev=None) -> tuple[np.ndarray, FilterInfo]:
        """The applied speeds (M,) m/s for the planned (v_hat, omega), and what the filter did.

        Only the speed limits bind the filtered speed, not the MPC's bound on the u2 increment: u2 =
        v - (1 + alpha^2) omega z3 scales with the distance from the transform's origin, so at 6 m a change
        of the planned turn rate alone moves it by metres per second (docs/SAFETY.md). Each robot's QP is
        first posed hard (x = [dv]); the robots whose rows cannot all be met (an empty interval, found in
        closed form) are solved again with the slack."""
        sc = self.sc
        info = FilterInfo()
        if not self.spec.avoid:
            return v_hat, info
        if self.spec.solve == "joint":
            return self._filter_joint(poses, leader, v_hat, omega, info, v_prev)
        robot, a, b = self.rows(poses, leader, v_hat, omega)
        info.rows = len(robot)
        need = np.unique(robot[b > 0])
        if not len(need):
            return v_hat, info          # nobody near enough to need more than their plan: exactly the plan
        keep = np.isin(robot, need)
        slot = np.searchsorted(need, robot[keep])
        order = np.argsort(slot, kind="stable")
        slot, a, b = slot[order], a[keep][order], b[keep][order]
        # the speed limits and at most dv_max of change; the plan itself is always allowed
        lo = np.minimum(np.maximum(sc.v_min - v_hat[need], -sc.dv_max), 0.0)
        hi = np.maximum(np.minimum(sc.v_max - v_hat[need], sc.dv_max), 0.0)
        # feasible interval of dv per robot: a dv >= b is dv >= b/a (a > 0), dv <= b/a (a < 0), 0 >= b (a = 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            q = b / a
        lo_f, hi_f = lo.copy(), hi.copy()
        np.maximum.at(lo_f, slot[a > 0], q[a > 0])
        np.minimum.at(hi_f, slot[a < 0], q[a < 0])
        bad = lo_f > hi_f
        bad[slot[(a == 0) & (b > 0)]] = True
        # with one variable only the tightest row on each side can bind: the others are left out (exactly)
        tight = np.zeros(len(a), bool)
        tight[_largest_per_slot(slot, q, a > 0)] = True
        tight[_largest_per_slot(slot, -q, a < 0)] = True
        x = np.zeros(len(need))
        for slack, sel in ((False, np.flatnonzero(~bad)), (True, np.flatnonzero(bad))):
            if not len(sel):
                continue
            rows = np.isin(slot, sel) & (tight | slack)
            xs = self._solve(self.qp(np.searchsorted(sel, slot[rows]), a[rows], b[rows], lo[sel], hi[sel],
                                     slack=slack), info)
            x[sel] = xs[:, 0]
            if slack:
                info.slack = float(sc.T * max(xs[:, 1].max(), 0.0))
        dv = np.clip(x, lo, hi)          # the limits hold even on an unconverged iterate
        v = v_hat.copy()
        v[need] = v_hat[need] + dv
        info.changed = v != v_hat
        return v, info

    def _filter_joint(self, poses, leader, v_hat, omega, info: FilterInfo, v_prev=None):
        """One QP per cluster of followers whose rows bind together, the whole shortfall in each pair's
        row (core.safety_joint), with the same bounds on dv as each robot's QP. The rows are linearised
        again at the filtered speeds (LINEARISATIONS passes): any unit normal gives a valid condition, the
        one at the filtered positions asks for less change than the one at the plan's. A pass that needs
        slack after one that did not is dropped (each pass's answer is safe for its own rows)."""
        sc = self.sc
        base = v_hat if v_prev is None else v_prev
        lo = np.minimum(np.maximum(sc.v_min, np.minimum(v_hat, base) - sc.dv_max) - v_hat, 0.0)
        hi = np.maximum(np.minimum(sc.v_max, np.maximum(v_hat, base) + sc.dv_max) - v_hat, 0.0)
        # the fastest a robot can move: within dv_max of its plan or of its last speed (the bounds above)
        vb = max(abs(sc.v_L), float(np.maximum(np.abs(v_hat), np.abs(base)).max(initial=0.0)) + sc.dv_max)
        v, out = v_hat, None
        near = self.near(poses, leader, omega, vb, lazy=True)     # the passes differ only in the speeds
        info.rows = len(near.i) + len(near.ii)
        near = near.within(poses, v_hat, np.maximum(-lo, hi))   # a pass's speeds stay within lo..hi of the plan
        for k in range(LINEARISATIONS):
            i, j, ai, aj, b = near.rows_at(poses, v)
            if k == 0:
                if not (b > 0).any():
                    return v_hat, info      # nobody near enough to need more than their plan: exactly the plan
            d = v - v_hat                   # the rows in dv from the plan
            b = b + ai * d[i] + np.where(j >= 0, aj * d[np.maximum(j, 0)], 0.0)
            step = joint_dv(lambda qp: self._solve(qp, info), sc.M, i, j, ai, aj, b, lo, hi, self._compiled(info))
            if out is not None and step.slack > 0 and out.slack == 0:
                break                       # the last pass met its rows without slack: keep that one
            out, v_new = step, v_hat + step.dv
            moved = float(np.abs(v_new - v).max())
            v = v_new
            if moved <= SETTLED:
                break
        assert out is not None
        info.changed = v != v_hat
        info.slack, info.slacked, info.clusters = out.slack, out.slacked, out.clusters
        # the plan itself is the problem: a robot that had to give way planned at (or past) a speed limit
        at_limit = (v_hat >= sc.v_max - LIMIT_TOL) | (v_hat <= sc.v_min + LIMIT_TOL)
        info.plan_limited = out.slacked & at_limit
        return v, info


def _largest_per_slot(slot: np.ndarray, key: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Index of the row with the largest key per slot among the rows in mask (slot sorted)."""
    idx = np.flatnonzero(mask)
    order = idx[np.lexsort((key[idx], slot[idx]))]
    s = slot[order]
    return order[np.r_[s[1:] != s[:-1], True]] if len(order) else order
