"""Compiled (numba) kernel for the per-step coordination loop with the GPNN: the fast path.

It runs, for one subsystem of one step, the rounds of the chosen scheme exactly as the numpy
reference in controller.py does (same formulas, same stopping rules); tests compare the two.
Per round and robot i (Jacobi: every robot reads the neighbours' previous broadcast Y; with seq, the first
round is the topological pass of core.topo: robots in `order`, each reading the broadcasts of this pass):
    e_free_i = c_i - (sum_j a_ij Y_j) @ G
    GPNN:   w = phi_i y + Pt_i e_free_i,  g = K(w - y) - w,  y += step_i g   until max|g| <= tol
            (at most min(max_iter, what is left of the robot's step budget) Euler steps; a QP not solved
            within them loses its error rows and is re-solved from y = 0 with a fresh budget, once per
            step: the infeasibility policy of controller.py)
    du_i = Z_i e_free_i + theta_i y
    Y'_i = Y0_i + Wd_i du_i                        (the plan or predicted trajectory it broadcasts)
"""
from __future__ import annotations

from typing import Any

import numpy as np

try:
    import numba
    HAVE_NUMBA = True
except ImportError:          # the numpy reference still works
    HAVE_NUMBA = False


def _gpnn_run(i, phi, step, rho, ls, hs, y, w, g, tol, allow):
    """Robot i's network from its current y until max|g| <= tol or `allow` Euler steps; (steps, residual)."""
    m = phi.shape[1]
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
        if not res > tol or k >= allow:
            return k, res
        st = step[i]
        for r in range(m):
            y[i, r] += st * g[r]
        k += 1


def _coordinate(indptr, indices, weights, c, G, Pt, Z, theta, phi, step, ls, hs, y,
                Y0, Wd, Y, rounds, exchange, coord_tol, tol, max_iter, dropped, remaining, budget, order, seq):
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
    failed = 0
    change = 0.0
    done_rounds = 0
    for rnd in range(rounds):
        gs = seq and rnd == 0            # the topological pass (core.topo): Y updated robot by robot, in order
        for ii in range(M):
            i = order[ii]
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
            k, res = _gpnn_run(i, phi, step, rho, ls, hs, y, w, g, tol, min(max_iter, remaining[i]))
            remaining[i] -= k
            if not res <= tol:                 # not solved as posed within the budget
                unsolved += 1
                if not dropped[i]:             # the error rows give way; re-solved cold with a fresh budget
                    dropped[i] = True
                    for r in range(n, n + q):
                        ls[i, r] = -np.inf
                        hs[i, r] = np.inf
                    for r in range(m):
                        y[i, r] = 0.0
                    remaining[i] = budget
                    k2, res = _gpnn_run(i, phi, step, rho, ls, hs, y, w, g, tol, min(max_iter, budget))
                    remaining[i] -= k2
                    k += k2
                if not res <= tol:
                    failed += 1
            it_sum += k
            if k > it_max:
                it_max = k
            if res > res_max or res != res:
                res_max = res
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
                if gs:
                    Y[i, a] = s
        done_rounds = rnd + 1
        if not exchange:
            break
        if gs:
            continue                     # the next round checks the pass by the rounds' own rule
        change = 0.0
        for i in range(M):
            for a in range(p):
                d = abs(Ynew[i, a] - Y[i, a])
                if d > change:
                    change = d
                Y[i, a] = Ynew[i, a]
        if change < coord_tol:
            break
    return du, Ynew, done_rounds, change, it_sum, it_max, res_max, unsolved, failed


# The compiled kernels below are None without numba; callers check HAVE_NUMBA (or the backend) first.
coordinate: Any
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


def _lam_max_small(H, Hinv, As):
    """lambda_max(phi) = lambda_max(H^-1 As' As), an n x n problem instead of m x m."""
    n = H.shape[0]
    G = np.empty((n, n))
    _mm(As.T, As, G)
    if n <= 2:         # closed form on K = H^-1 G (real spectrum: similar to a symmetric PSD matrix)
        K = np.empty((n, n))
        _mm(Hinv, G, K)
        if n == 1:
            return K[0, 0]
        half = 0.5 * (K[0, 0] + K[1, 1])
        return half + np.sqrt(max(half * half - (K[0, 0] * K[1, 1] - K[0, 1] * K[1, 0]), 0.0))
    Li = np.linalg.inv(np.linalg.cholesky(H))          # symmetric form L^-1 G L^-T, H = L L'
    C = Li @ G @ Li.T
    return np.linalg.eigvalsh(0.5 * (C + C.T))[-1]


def _mm(X, Y, out):
    """out = X @ Y by loops: on these 1-10 wide matrices a BLAS call per robot costs more than the work."""
    for r in range(X.shape[0]):
        for c in range(Y.shape[1]):
            acc = 0.0
            for k in range(X.shape[1]):
                acc += X[r, k] * Y[k, c]
            out[r, c] = acc


def _factor(S, Q, R, Ct, step_factor):
    """Compiled twin of SubSolver.factor for one subsystem: H, A, then the GPNN factors
    (Hinv, d, As, theta, phi, step) and Z, Pt, robot by robot."""
    M, q, n = S.shape
    m = 2 * n + q
    H = np.empty((M, n, n))
    A = np.zeros((M, m, n))
    Hinv = np.empty((M, n, n))
    d = np.empty((M, m))
    As = np.empty((M, m, n))
    theta = np.empty((M, n, m))
    phi = np.empty((M, m, m))
    step = np.empty((M, 1))
    Z = np.empty((M, n, q))
    Pt = np.empty((M, m, q))
    HA = np.empty((n, m))
    for i in range(M):
        Si = S[i]
        Hi = H[i]
        _mm(Si.T, Si, Hi)
        for r in range(n):
            for c in range(n):
                Hi[r, c] = 2.0 * (Q * Hi[r, c] + (R if r == c else 0.0))
        A[i, :n] = Ct
        A[i, n:n + q] = Si
        for l in range(n):
            A[i, n + q + l, l] = 1.0
        Hv = Hinv[i]
        if n == 1:
            Hv[0, 0] = 1.0 / Hi[0, 0]
        elif n == 2:       # the paper's N_u = 2: closed form
            det = Hi[0, 0] * Hi[1, 1] - Hi[0, 1] * Hi[1, 0]
            Hv[0, 0], Hv[1, 1] = Hi[1, 1] / det, Hi[0, 0] / det
            Hv[0, 1], Hv[1, 0] = -Hi[0, 1] / det, -Hi[1, 0] / det
        else:
            Hv[:, :] = np.linalg.inv(Hi)
        _mm(Hv, A[i].T, HA)
        for r in range(m):
            acc = 0.0
            for l in range(n):
                acc += A[i, r, l] * HA[l, r]
            d[i, r] = 1.0 / np.sqrt(max(acc, 1e-300))
        for r in range(m):
            for l in range(n):
                As[i, r, l] = A[i, r, l] * d[i, r]
                theta[i, l, r] = HA[l, r] * d[i, r]
        _mm(As[i], theta[i], phi[i])
        step[i, 0] = step_factor / _lam_max_small(Hi, Hv, As[i])
        _mm(Hv, Si.T, Z[i])
        for l in range(n):
            for b in range(q):
                Z[i, l, b] *= -2.0 * Q
        _mm(As[i], Z[i], Pt[i])
        for b in range(q):
            Pt[i, n + b, b] += d[i, n + b]
    return H, A, Hinv, d, As, theta, phi, step, Z, Pt


def _lateral_model(x2, x3, u2_prev, a, plan, TC, T):
    """Compiled twin of Controller.lateral_model (the same recursions, robot by robot)."""
    M, N = plan.shape
    Nu = TC.shape[1]
    Xi_free = np.empty((M, N, 2))
    X = np.empty((M, N, 2, Nu))
    z3_now = np.empty((M, N))
    for i in range(M):
        y2, y3 = x2[i], x3[i]
        s2 = np.zeros(Nu)
        s3 = np.zeros(Nu)
        for p in range(N):
            z3_now[i, p] = y3
            ap = T * a[i, p]
            op = T * plan[i, p]
            for l in range(Nu):
                n2 = s2[l] + ap * s2[l] + TC[p, l]
                s3[l] = s3[l] + op * s2[l] - ap * s3[l]
                s2[l] = n2
                X[i, p, 0, l] = s2[l]
                X[i, p, 1, l] = s3[l]
            y2, y3 = y2 + T * u2_prev[i] + ap * y2, y3 + op * y2 - ap * y3
            Xi_free[i, p, 0] = y2
            Xi_free[i, p, 1] = y3
    return Xi_free, X, z3_now


def _propagate_xi(xi0, v, omega, N, T, alpha, s):
    """Compiled twin of model.propagate_xi_physical for xi0 (M, 2), v and omega (M,) -> (M, N, 2)."""
    M = xi0.shape[0]
    out = np.empty((M, N, 2))
    for i in range(M):
        Tv, Tw = T * v[i], T * omega[i]
        Ta, k2 = alpha * s * Tw, (1.0 + alpha * alpha) * Tw
        x2, x3 = xi0[i, 0], xi0[i, 1]
        for p in range(N):
            x2, x3 = x2 + Tv - k2 * x3 + Ta * x2, x3 + Tw * x2 - Ta * x3
            out[i, p, 0], out[i, p, 1] = x2, x3
    return out


def _gpnn_batch(phi, step, rho, ls, hs, y, tol, max_iter):
    """A batch of independent GPNNs run one after the other by _gpnn_run (the safety filter's cluster QPs,
    too small for numpy's per-iteration overhead): y (B, m) updated; returns y, iterations (B,), residual (B,)."""
    B, m = rho.shape
    it = np.zeros(B, dtype=np.int64)
    res = np.zeros(B)
    w = np.empty(m)
    g = np.empty(m)
    for b in range(B):
        k, r = _gpnn_run(b, phi, step, rho[b], ls, hs, y, w, g, tol, max_iter)
        it[b] = k
        res[b] = r
    return y, it, res


def gpnn_batch(phi, step, rho, ls, hs, y, tol: float, max_iter):
    """gpnn_iterate's compiled twin (core.solvers): phi (B, m, m), step (B, 1), rho/ls/hs/y (B, m) scaled."""
    y = np.ascontiguousarray(y, dtype=float).copy()
    return _gpnn_batch(np.ascontiguousarray(phi), np.ascontiguousarray(step[:, 0]), np.ascontiguousarray(rho),
                       np.ascontiguousarray(ls), np.ascontiguousarray(hs), y, float(tol), int(max_iter))


factor: Any
lateral_model: Any
propagate_xi: Any
if HAVE_NUMBA:
    _gpnn_run = numba.njit(cache=True)(_gpnn_run)
    _gpnn_batch = numba.njit(cache=True)(_gpnn_batch)
    propagate_xi = numba.njit(cache=True)(_propagate_xi)
    _mm = numba.njit(cache=True)(_mm)
    _lam_max_small = numba.njit(cache=True)(_lam_max_small)
    factor = numba.njit(cache=True)(_factor)
    lateral_model = numba.njit(cache=True)(_lateral_model)
else:  # pragma: no cover
    factor = lateral_model = propagate_xi = None
