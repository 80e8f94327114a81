"""Compiled (numba) kernel for the per-step coordination loop with the GPNN: the fast path.

It runs, for one subsystem of one step, the rounds of the chosen scheme exactly as the numpy
reference in controller.py does (same formulas, same stopping rules); tests compare the two.
Per round and robot i (Jacobi: every robot reads the neighbours' previous broadcast Y):
    e_free_i = c_i - (sum_j a_ij Y_j) @ G
    GPNN:   w = phi_i y + Pt_i e_free_i,  g = K(w - y) - w,  y += step_i g   until max|g| <= tol
    du_i = Z_i e_free_i + theta_i y
    Y'_i = Y0_i + Wd_i du_i                        (the plan or predicted trajectory it broadcasts)
"""
from __future__ import annotations

import numpy as np

try:
    import numba
    HAVE_NUMBA = True
except ImportError:          # the numpy reference still works
    HAVE_NUMBA = False


def _coordinate(indptr, indices, weights, c, G, Pt, Z, theta, phi, step, ls, hs, y,
                Y0, Wd, Y, rounds, exchange, coord_tol, tol, max_iter):
    M, q = c.shape
    p = Y.shape[1]
    m = phi.shape[1]
    n = Z.shape[1]
    du = np.zeros((M, n))
    Ynew = np.empty_like(Y)
    nb = np.empty(p)
    ef = np.empty(q)
    rho = np.empty(m)
    w = np.empty(m)
    g = np.empty(m)
    it_sum = 0
    it_max = 0
    res_max = 0.0
    unsolved = 0
    change = 0.0
    done_rounds = 0
    for rnd in range(rounds):
        res_max = 0.0
        unsolved = 0
        for i in range(M):
            for a in range(p):
                nb[a] = 0.0
            for e in range(indptr[i], indptr[i + 1]):
                j = indices[e]
                wt = weights[e]
                for a in range(p):
                    nb[a] += wt * Y[j, a]
            for b in range(q):
                s = c[i, b]
                for a in range(p):
                    s -= nb[a] * G[a, b]
                ef[b] = s
            for r in range(m):
                s = 0.0
                for b in range(q):
                    s += Pt[i, r, b] * ef[b]
                rho[r] = s
            k = 0
            while True:
                res = 0.0
                for r in range(m):
                    s = rho[r]
                    for t in range(m):
                        s += phi[i, r, t] * y[i, t]
                    w[r] = s
                for r in range(m):
                    u = w[r] - y[i, r]
                    if u < ls[i, r]:
                        u = ls[i, r]
                    elif u > hs[i, r]:
                        u = hs[i, r]
                    gr = u - w[r]
                    g[r] = gr
                    if abs(gr) > res:
                        res = abs(gr)
                if not res > tol or k >= max_iter:
                    break
                st = step[i]
                for r in range(m):
                    y[i, r] += st * g[r]
                k += 1
            it_sum += k
            if k > it_max:
                it_max = k
            if res > res_max:
                res_max = res
            if not res <= tol:
                unsolved += 1
            for l in range(n):
                s = 0.0
                for b in range(q):
                    s += Z[i, l, b] * ef[b]
                for r in range(m):
                    s += theta[i, l, r] * y[i, r]
                du[i, l] = s
            for a in range(p):
                s = Y0[i, a]
                for l in range(n):
                    s += Wd[i, a, l] * du[i, l]
                Ynew[i, a] = s
        done_rounds = rnd + 1
        if not exchange:
            break
        change = 0.0
        for i in range(M):
            for a in range(p):
                d = abs(Ynew[i, a] - Y[i, a])
                if d > change:
                    change = d
                Y[i, a] = Ynew[i, a]
        if change < coord_tol:
            break
    return du, Ynew, done_rounds, change, it_sum, it_max, res_max, unsolved


if HAVE_NUMBA:
    coordinate = numba.njit(cache=True, fastmath=False)(_coordinate)
else:  # pragma: no cover
    coordinate = None


def csr(A: np.ndarray):
    """CSR arrays of the adjacency (row = receiver): indptr, indices, weights."""
    rows, cols = np.nonzero(A)
    indptr = np.zeros(A.shape[0] + 1, dtype=np.int64)
    np.add.at(indptr, rows + 1, 1)
    return np.cumsum(indptr), cols.astype(np.int64), A[rows, cols].astype(float)
