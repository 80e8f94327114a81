"""Compiled (numba) twins of the joint safety filter's bookkeeping (core.safety_joint): at 100 followers
numpy's per-call overhead, not the arithmetic, set the filter's cost. Each twin gives exactly its numpy
reference's answer (integers; the rows by the same floating-point operations in the same order); tests
compare them."""
from __future__ import annotations

import math

import numpy as np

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


labels = rank = rows = None
if HAVE_NUMBA:
    import numba
    labels = numba.njit(cache=True)(_labels)
    rank = numba.njit(cache=True)(_rank)
    _unit = numba.njit(cache=True)(_unit)
    rows = numba.njit(cache=True)(_rows)
