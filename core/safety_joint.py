"""The joint safety QP: one speed-only QP per cluster of followers whose separation rows bind together.

Each row of core.safety's filter couples two robots, ai dv_i + aj dv_j >= short (m), with the whole
shortfall of the pair (not split 50/50): the cluster decides who gives way. A cluster is a connected
component of the followers joined by the rows in the working set; rows against the leader or an obstacle
touch one follower only. The cluster's QP, in x = [dv (n), s (m)] (dv m/s, s >= 0 the slack of each row,
m):

    min sum dv^2 + w sum s^2 + rho sum s   s.t.  ai dv_i + aj dv_j + s_k >= short_k   (each row k)
                                                 lo <= dv <= hi,  s >= 0

with lo, hi the speed limits and the change bound dv_max (the plan always allowed). The linear price rho
makes the slack an exact penalty: a cluster whose rows can all be met within the limits uses none (as
long as no row's multiplier exceeds rho), one that cannot ('infeasible') uses the least it needs, and
that slack is counted with the cluster's robots. The limits never give way.

Working set: the rows that ask for more than the plan (short > 0) first; a row the solution then breaks
joins and the clusters are solved again, until none breaks (at most ROUNDS times). The optimum of the
working set that meets every row is the optimum of the full QP. The QPs of all clusters are solved in
batches (clusters padded to a common size per power-of-two bucket), by the GPNN or by DAQP (solver method
'exact'), as the filter's per-robot QPs are.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import safety_kernels
from .qp import QP

SLACK_WEIGHT = 100.0   # w, (m/s)^2 per m^2, about 1 / (n.g)^2 = 1 / T^2: a row's slack and speed parts weigh
                       # alike in the GPNN's metric, so the row is parallel neither to the speed bounds nor
                       # to s >= 0 (either makes the network crawl: 1e5 Euler steps and more)
SLACK_PRICE = 1e3      # rho, (m/s)^2 per m: the slack's linear price; exact while multipliers stay below it
ROUNDS = 8             # working-set rounds per step: rows broken by a solution join and are solved again
SLACK_TOL = 1e-9       # m: slack below this (the solver's tolerance) is none
MARGIN = 1e-6          # m asked beyond each row's distance: the solver's tolerance and trajectory.csv's
                       # rounding never turn an exactly met row into a contact


@dataclass
class JointOutcome:
    """The joint solve of one period: dv (M,) m/s, the largest slack (m), followers of clusters that
    needed slack (M,) bool, clusters solved, the largest cluster (followers), working-set rounds."""
    dv: np.ndarray
    slack: float
    slacked: np.ndarray
    clusters: int
    largest: int
    rounds: int


def cluster_labels(M: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Cluster of every follower (M,) over the rows (i, j) (j < 0: no second follower), -1 for a follower
    in no row: connected components of the graph of follower pairs, by spreading the smallest index along
    the pairs (with pointer jumping; as many sweeps as the longest chain needs, few in a crowd)."""
    pair = j >= 0
    a, b = i[pair], j[pair]
    lab = np.arange(M)
    while len(a):
        m = np.minimum(lab[a], lab[b])
        new = lab.copy()
        np.minimum.at(new, a, m)
        np.minimum.at(new, b, m)
        new = new[new]                       # pointer jumping: a label's own label is no larger
        if np.array_equal(new, lab):
            break
        lab = new
    used = np.zeros(M, bool)
    used[i] = True
    used[b] = True
    out = np.full(M, -1)
    _, out[used] = np.unique(lab[used], return_inverse=True)
    return out


def _rank(key: np.ndarray) -> np.ndarray:
    """Position of each element among the elements with the same key (0, 1, ...), in order of appearance."""
    order = np.argsort(key, kind="stable")
    k = key[order]
    start = np.r_[0, np.flatnonzero(k[1:] != k[:-1]) + 1]
    pos = np.arange(len(k)) - np.repeat(start, np.diff(np.r_[start, len(k)]))
    out = np.empty_like(pos)
    out[order] = pos
    return out


def cluster_qp(cl, loc, rc, ai, aj, b, lo, hi, n: int, m: int) -> QP:
    """The batch of cluster QPs (B clusters, padded to n followers and m rows) in x = [dv (n), s (m)].

    Rows (m + n + m): the separation rows ai dv_loc_i + aj dv_loc_j + s >= b (cluster cl (r,), local
    robots loc (r, 2) (-1: none), local row rc (r,)); lo <= dv <= hi (lo, hi (B, n)); s >= 0. Padding
    rows stay zero (inert in the GPNN, ignored by DAQP), padding variables are free and stay 0."""
    B = lo.shape[0]
    nv = n + m
    A = np.zeros((B, 2 * m + n, nv))
    l = np.full((B, 2 * m + n), -np.inf)
    h = np.full((B, 2 * m + n), np.inf)
    A[cl, rc, loc[:, 0]] = ai
    two = loc[:, 1] >= 0
    A[cl[two], rc[two], loc[two, 1]] = aj[two]
    A[cl, rc, n + rc] = 1.0
    l[cl, rc] = b
    k = np.arange(n)
    A[:, m + k, k] = 1.0
    l[:, m:m + n], h[:, m:m + n] = lo, hi
    A[cl, m + n + rc, n + rc] = 1.0
    l[cl, m + n + rc] = 0.0
    H = np.zeros((B, nv, nv))
    H[:, k, k] = 2.0
    H[:, n + np.arange(m), n + np.arange(m)] = 2.0 * SLACK_WEIGHT
    r = np.zeros((B, nv))
    r[cl, n + rc] = SLACK_PRICE
    return QP(H, r, A, l, h)


def solve_clusters(solve, M: int, i, j, ai, aj, b, lo, hi):
    """dv (M,) m/s and each row's slack (r,) m for the rows (i, j, ai, aj, b) of the working set, one QP
    per cluster; lo, hi (M,) the bounds of dv. solve(qp) -> x (B, nv) is the filter's solver."""
    lab = (safety_kernels.labels or cluster_labels)(M, i, j)
    rank = safety_kernels.rank or _rank      # the compiled twins: numpy's call overhead dominated here
    C = int(lab.max(initial=-1)) + 1
    members = np.flatnonzero(lab >= 0)
    size = np.bincount(lab[members], minlength=C)
    loc_of = np.full(M, -1)
    loc_of[members] = rank(lab[members])
    cl = lab[i]
    rows = np.bincount(cl, minlength=C)
    rc = rank(cl)
    loc = np.stack([loc_of[i], np.where(j >= 0, loc_of[np.maximum(j, 0)], -1)], axis=1)
    dv = np.zeros(M)
    s = np.zeros(len(i))
    bucket = np.ceil(np.log2(2 * rows + size)).astype(int)
    for key in np.unique(bucket):                 # a few sizes, each solved as one batch
        cs = np.flatnonzero(bucket == key)
        which = np.full(C, -1)
        which[cs] = np.arange(len(cs))
        n, m = int(size[cs].max()), int(rows[cs].max())
        sel = np.flatnonzero(which[cl] >= 0)
        mem = members[which[lab[members]] >= 0]
        blo = np.zeros((len(cs), n))
        bhi = np.zeros((len(cs), n))
        blo[which[lab[mem]], loc_of[mem]] = lo[mem]
        bhi[which[lab[mem]], loc_of[mem]] = hi[mem]
        qp = cluster_qp(which[cl[sel]], loc[sel], rc[sel], ai[sel], aj[sel], b[sel], blo, bhi, n, m)
        x = solve(qp)
        dv[mem] = np.clip(x[which[lab[mem]], loc_of[mem]], lo[mem], hi[mem])
        s[sel] = np.maximum(x[which[cl[sel]], n + rc[sel]], 0.0)
    return dv, s, lab, size


def joint_dv(solve, M: int, i, j, ai, aj, b, lo, hi, clusters=None) -> JointOutcome:
    """The joint filter's speed changes for all of a period's rows (i, j, ai, aj, b): the working set of
    the rows that bind, grown by the rows its solution breaks (module docstring). clusters: solve_clusters'
    compiled twin, (M, i, j, ai, aj, b, lo, hi) -> (dv, s, labels, sizes) (None: solve_clusters with solve)."""
    jj = np.maximum(j, 0)
    aj = np.where(j >= 0, aj, 0.0)
    b = b + MARGIN
    work = b > 0
    for rnd in range(1, ROUNDS + 1):  # noqa: B007 (the round count is reported)
        w = np.flatnonzero(work)
        if clusters is None:
            dv, s, lab, size = solve_clusters(solve, M, i[w], j[w], ai[w], aj[w], b[w], lo, hi)
        else:
            dv, s, lab, size = clusters(M, i[w], j[w], ai[w], aj[w], b[w], lo, hi)
        broken = ~work & (ai * dv[i] + aj * dv[jj] < b - SLACK_TOL)
        if not broken.any():
            break
        work |= broken
    slack_m = np.where(s > SLACK_TOL, s, 0.0)
    slacked = np.zeros(M, bool)
    bad = np.unique(lab[i[w][slack_m > 0]])
    slacked[np.isin(lab, bad) & (lab >= 0)] = True
    return JointOutcome(dv=dv, slack=float(slack_m.max(initial=0.0)), slacked=slacked, clusters=len(size),
                        largest=int(size.max(initial=0)), rounds=rnd)
