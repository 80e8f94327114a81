"""Compiled (numba) twins of the joint safety filter's bookkeeping (core.safety_joint): at 100 followers
numpy's per-call overhead, not the arithmetic, set the filter's cost. Each twin gives exactly its numpy
reference's answer (integers; the rows by the same floating-point operations in the same order); tests
compare them."""
from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

from . import kernels
from .kernels import HAVE_NUMBA


def _labels(M, i, j):
    """cluster_labels' twin: union-find with the smallest index as each root, then components numbered
    in the order of their smallest follower (-1: in no row)."""
    root = np.arange(M)
    for k in range(len(i)):
        if j[k] < 0:
            continue
        a, b = i[k], j[k]
        while root[a] != a:
            a = root[a]
        while root[b] != b:
            b = root[b]
        if a < b:
            root[b] = a
        elif b < a:
            root[a] = b
    used = np.zeros(M, np.bool_)
    for k in range(len(i)):
        used[i[k]] = True
        if j[k] >= 0:
            used[j[k]] = True
    out = np.full(M, -1)
    n = 0
    for a in range(M):          # a component's smallest follower comes first, and roots are smallest
        r = a
        while root[r] != r:
            r = root[r]
        root[a] = r
        if used[a]:
            if r == a:
                out[a] = n
                n += 1
            else:
                out[a] = out[r]
    return out


def _rank(key):
    """_rank's twin for keys >= 0: the position of each element among those with the same key."""
    count = np.zeros(key.max() + 1 if len(key) else 0, np.int64)
    out = np.empty(len(key), np.int64)
    for k in range(len(key)):
        out[k] = count[key[k]]
        count[key[k]] += 1
    return out


def _unit(dx, dy, fx, fy):
    """core.safety._unit of one row: (dx, dy) normalised, else the fallback's direction, else the x axis."""
    n = math.hypot(dx, dy)
    if n > 1e-12:
        return dx / n, dy / n
    dx, dy = fx, fy
    if not math.hypot(dx, dy) > 1e-12:
        dx, dy = 1.0, 0.0
    n = max(math.hypot(dx, dy), 1e-300)
    return dx / n, dy / n


def _rows(poses, v, g, p_now, lead, i, j, D, ii, c, Do):
    """_Near.rows_at's twin, the same operations row by row: (i, j, ai, aj, short) of the pairs (j = -1:
    the leader) then of the obstacles (j = -2)."""
    M = g.shape[0]
    n, k = len(i), len(ii)
    ri = np.empty(n + k, np.intp)
    rj = np.empty(n + k, np.intp)
    ai = np.empty(n + k)
    aj = np.empty(n + k)
    b = np.empty(n + k)
    for r in range(n):
        a, e = i[r], j[r]
        xa, ya = poses[a, 0] + v[a] * g[a, 0], poses[a, 1] + v[a] * g[a, 1]
        if e < M:
            xe, ye = poses[e, 0] + v[e] * g[e, 0], poses[e, 1] + v[e] * g[e, 1]
        else:
            xe, ye = lead[0], lead[1]
        dx, dy = xa - xe, ya - ye
        nx, ny = _unit(dx, dy, p_now[a, 0] - p_now[e, 0], p_now[a, 1] - p_now[e, 1])
        ri[r] = a
        ai[r] = nx * g[a, 0] + ny * g[a, 1]
        if e < M:
            rj[r] = e
            aj[r] = -(nx * g[e, 0] + ny * g[e, 1])
        else:
            rj[r] = -1
            aj[r] = 0.0
        b[r] = D[r] - math.hypot(dx, dy)
    for q in range(k):
        a, r = ii[q], n + q
        dx = poses[a, 0] + v[a] * g[a, 0] - c[q, 0]
        dy = poses[a, 1] + v[a] * g[a, 1] - c[q, 1]
        nx, ny = _unit(dx, dy, p_now[a, 0] - c[q, 0], p_now[a, 1] - c[q, 1])
        ri[r] = a
        rj[r] = -2
        ai[r] = nx * g[a, 0] + ny * g[a, 1]
        aj[r] = 0.0
        b[r] = Do[q] - math.hypot(dx, dy)
    return ri, rj, ai, aj, b


def _diag_qp(Hd, r, A, l, h, step_scale, tol, max_iter):
    """The GPNN on one QP with a diagonal Hessian: core.solvers' gpnn_factor + gpnn_solve (with
    kernels.gpnn_batch's network, from y = 0) + qp.kkt_residual, the same formulas, compiled. Hd (n,) the
    diagonal of H, r (n,), A (m, n), l, h (m,); returns x (n,), iterations, KKT residual."""
    m, n = A.shape
    phi = np.zeros((1, m, m))
    step = np.empty(1)
    ls = np.empty((1, m))
    hs = np.empty((1, m))
    y = np.zeros((1, m))
    w = np.empty(m)
    g = np.empty(m)
    rho = np.empty(m)
    theta = np.empty((n, m))
    d = np.empty(m)
    zeta = np.empty(n)
    x = np.empty(n)
    hinv = np.empty(n)
    for i in range(n):
        hinv[i] = 1.0 / Hd[i]                   # H^-1 (H diagonal), as LAPACK's inverse gives it
        zeta[i] = -(hinv[i] * r[i])
    for k in range(m):
        s = 0.0
        for i in range(n):
            theta[i, k] = hinv[i] * A[k, i]      # H^-1 A'
            s += A[k, i] * theta[i, k]
        d[k] = 1.0 / math.sqrt(max(s, 1e-300))
        for i in range(n):
            theta[i, k] *= d[k]
    for k in range(m):
        s = 0.0
        for i in range(n):
            s += A[k, i] * d[k] * zeta[i]
        rho[k] = s
        for q in range(m):
            s = 0.0
            for i in range(n):
                s += A[k, i] * d[k] * theta[i, q]
            phi[0, k, q] = s
        ls[0, k] = l[k] * d[k]
        hs[0, k] = h[k] * d[k]
    step[0] = step_scale / np.linalg.eigvalsh(phi[0]).max()   # phi = As H^-1 As' is symmetric PSD
    it, _ = kernels._gpnn_run(0, phi, step, rho, ls, hs, y, w, g, tol, max_iter)
    for i in range(n):
        s = zeta[i]
        for k in range(m):
            s += theta[i, k] * y[0, k]
        x[i] = s
    res = 0.0
    for i in range(n):                      # stationarity H x + r - A' y
        s = Hd[i] * x[i] + r[i]
        for k in range(m):
            s -= A[k, i] * (y[0, k] * d[k])
        res = max(res, abs(s))
    for k in range(m):
        yk = y[0, k] * d[k]
        ax = 0.0
        for i in range(n):
            ax += A[k, i] * x[i]
        res = max(res, l[k] - ax, ax - h[k])
        gap = 0.0
        if yk > 0:
            gap = min(yk, abs(ax - l[k]))
        elif yk < 0:
            gap = min(-yk, abs(h[k] - ax))
        if gap != gap:
            gap = math.inf
        res = max(res, gap)
    return x, it, res


def _clusters(M, i, j, ai, aj, b, lo, hi, weight, price, step_scale, tol, max_iter):
    """core.safety_joint.solve_clusters with the GPNN, compiled: every cluster's QP (cluster_qp's rows, its
    followers in index order, its rows in order of appearance) solved unpadded by _diag_qp (padding is
    inert in the network). Returns dv (M,), each row's slack s (r,), labels (M,), sizes (C,), the
    network's iterations (summed) and the largest KKT residual."""
    lab = _labels(M, i, j)
    C = lab.max() + 1 if M else 0
    size = np.zeros(C, np.int64)
    loc = np.full(M, -1)
    for a in range(M):
        if lab[a] >= 0:
            loc[a] = size[lab[a]]
            size[lab[a]] += 1
    nrow = np.zeros(C, np.int64)
    for k in range(len(i)):
        nrow[lab[i[k]]] += 1
    first = np.zeros(C + 1, np.int64)      # rows of each cluster, in order of appearance
    for c in range(C):
        first[c + 1] = first[c] + nrow[c]
    order = np.empty(len(i), np.int64)
    fill = first[:-1].copy()
    for k in range(len(i)):
        c = lab[i[k]]
        order[fill[c]] = k
        fill[c] += 1
    fol = np.empty(M, np.int64)             # followers of each cluster, in index order
    ffirst = np.zeros(C + 1, np.int64)
    for c in range(C):
        ffirst[c + 1] = ffirst[c] + size[c]
    ffill = ffirst[:-1].copy()
    for a in range(M):
        if lab[a] >= 0:
            fol[ffill[lab[a]]] = a
            ffill[lab[a]] += 1
    dv = np.zeros(M)
    s = np.zeros(len(i))
    iters = 0
    resid = 0.0
    for c in range(C):
        n, m = size[c], nrow[c]
        A = np.zeros((2 * m + n, n + m))
        l = np.full(2 * m + n, -np.inf)
        h = np.full(2 * m + n, np.inf)
        Hd = np.full(n + m, 2.0 * weight)
        r = np.full(n + m, price)
        for q in range(n):
            Hd[q] = 2.0
            r[q] = 0.0
            a = fol[ffirst[c] + q]
            A[m + q, q] = 1.0
            l[m + q] = lo[a]
            h[m + q] = hi[a]
        for q in range(m):
            k = order[first[c] + q]
            A[q, loc[i[k]]] = ai[k]
            if j[k] >= 0:
                A[q, loc[j[k]]] = aj[k]
            A[q, n + q] = 1.0
            l[q] = b[k]
            A[m + n + q, n + q] = 1.0
            l[m + n + q] = 0.0
        x, it, res = _diag_qp(Hd, r, A, l, h, step_scale, tol, max_iter)
        iters += it
        resid = max(resid, res)
        for q in range(n):
            a = fol[ffirst[c] + q]
            dv[a] = min(max(x[q], lo[a]), hi[a])
        for q in range(m):
            s[order[first[c] + q]] = max(x[n + q], 0.0)
    return dv, s, lab, size, iters, resid


def _pairs_within(i, j, p_now, ph, rl, dmin, keep_gamma, margin, cushion):
    """SafetyFilter.near's pair bounds D and _Near.within's pre-check in one pass, the same operations:
    robot pairs (i, j) (n,) within reach, centres now p_now and predicted at the plan ph (M + 1, 2), reach
    rl (M + 1,) m; D = dmin + keep_gamma (|p_now_i - p_now_j| - dmin), keep when |ph_i - ph_j|^2 <=
    (D + E + margin + cushion)^2 + E^2, E = rl_i + rl_j. Returns the kept i, j, D in their order."""
    n = len(i)
    ki = np.empty(n, np.intp)
    kj = np.empty(n, np.intp)
    kD = np.empty(n)
    c = 0
    for r in range(n):
        a, e = i[r], j[r]
        D = dmin + keep_gamma * (math.hypot(p_now[a, 0] - p_now[e, 0], p_now[a, 1] - p_now[e, 1]) - dmin)
        d0 = ph[a, 0] - ph[e, 0]
        d1 = ph[a, 1] - ph[e, 1]
        E = rl[a] + rl[e]
        if d0 ** 2 + d1 ** 2 <= (D + E + margin + cushion) ** 2 + E ** 2:
            ki[c], kj[c], kD[c] = a, e, D
            c += 1
    return ki[:c], kj[:c], kD[:c]


pairs_within: Any = None
clusters: Any = None
labels = rank = rows = None
if HAVE_NUMBA and "mutmut" in sys.modules:
    # mutation testing: numba cannot compile mutmut's trampolines, so the twins run as plain Python (the
    # same operations), and the tests that compare them with their numpy references still judge each mutant
    rank, rows, labels, clusters, pairs_within = _rank, _rows, _labels, _clusters, _pairs_within

    class _CMath:
        """math as numba compiles it: hypot is the C library's (numpy's), CPython's differs in the last bit."""
        hypot = staticmethod(lambda x, y: float(np.hypot(x, y)))
        sqrt = staticmethod(math.sqrt)
        inf = math.inf
    math = _CMath()  # type: ignore[assignment]
elif HAVE_NUMBA:
    import numba
    rank = numba.njit(cache=True)(_rank)
    _unit = numba.njit(cache=True)(_unit)
    rows = numba.njit(cache=True)(_rows)
    _diag_qp = numba.njit(cache=True)(_diag_qp)
    _labels = numba.njit(cache=True)(_labels)
    labels = _labels
    clusters = numba.njit(cache=True)(_clusters)
    pairs_within = numba.njit(cache=True)(_pairs_within)
