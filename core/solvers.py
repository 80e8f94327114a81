"""QP solvers on a batch of robots' QPs: the GPNN (ours) and an exact reference (DAQP).

The GPNN follows NOTES item 10: the network state is the dual variable y (one neuron per constraint
row), integrated with explicit Euler,
    gamma dy/dt = K((phi - I) y + rho) - (phi y + rho),   x = zeta + theta y,
with theta = H^-1 A', phi = A H^-1 A', zeta = -H^-1 r, rho = A zeta and K the projection onto [l, h].
Rows are pre-scaled so that diag(phi) = 1. On each linear piece explicit Euler is stable for steps
below 2 / lambda_max(phi); the step is 1.5 / lambda_max(phi) (1.5x fewer iterations than 1 / lambda_max
on 2000 random QPs of the paper's shapes, the same solutions to 1e-11).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .qp import QP, Solution, kkt_residual

STEP = 1.5   # Euler step in units of 1 / lambda_max(phi)


@dataclass
class GpnnFactors:
    """Everything of a QP batch that does not depend on r, l, h: computed once per step."""
    Hinv: np.ndarray    # (M, n, n)
    d: np.ndarray       # (M, m) row scaling, A_s = d * A
    phi: np.ndarray     # (M, m, m) scaled A H^-1 A'
    theta: np.ndarray   # (M, n, m) H^-1 A_s'
    As: np.ndarray      # (M, m, n)
    step: np.ndarray    # (M, 1) Euler step


def _inv(H: np.ndarray) -> np.ndarray:
    if H.shape[1] == 2:       # the paper's N_u = 2: closed form, much cheaper than a batched LAPACK call
        out = np.empty_like(H)
        out[:, 0, 0], out[:, 1, 1] = H[:, 1, 1], H[:, 0, 0]
        out[:, 0, 1], out[:, 1, 0] = -H[:, 0, 1], -H[:, 1, 0]
        out /= (H[:, 0, 0] * H[:, 1, 1] - H[:, 0, 1] * H[:, 1, 0])[:, None, None]
        return out
    return np.linalg.inv(H)


def _lam_max(S: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of a batch of n x n matrices similar to symmetric PSD ones (real spectrum)."""
    n = S.shape[1]
    if n == 1:
        return S[:, 0, 0].copy()
    if n == 2:
        half = 0.5 * (S[:, 0, 0] + S[:, 1, 1])
        det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
        return half + np.sqrt(np.maximum(half * half - det, 0.0))
    return np.linalg.eigvals(S).real.max(axis=1)   # real up to rounding


def gpnn_factor(H: np.ndarray, A: np.ndarray) -> GpnnFactors:
    """The GPNN's factors of a QP batch, H (M, n, n) and A (M, m, n): what does not depend on r, l, h."""
    Hinv = _inv(H)
    HA = Hinv @ np.swapaxes(A, 1, 2)                    # H^-1 A'  (M, n, m)
    diag = np.einsum("bmi,bim->bm", A, HA)
    d = 1.0 / np.sqrt(np.maximum(diag, 1e-300))
    As = A * d[:, :, None]
    theta = HA * d[:, None, :]
    phi = As @ theta
    lam = _lam_max(theta @ As)      # lambda_max(phi) = lambda_max(theta As): an n x n problem
    return GpnnFactors(Hinv, d, phi, theta, As, (STEP / lam)[:, None])


def gpnn_iterate(phi, step, rho, ls, hs, y, tol: float, max_iter):
    """Euler-integrate the scaled dual networks until each robot's residual max|K(w - y) - w| <= tol.

    phi (M, m, m), step (M, 1), rho/ls/hs/y (M, m) scaled; max_iter: the iterations allowed, one number
    or one per robot (M,). Robots that have converged or used their allowance stop (their network is
    frozen) while the others go on. Returns y, iterations (M,), residual (M,).
    """
    M = rho.shape[0]
    y = y.copy()
    iters = np.zeros(M, dtype=np.int64)
    res = np.empty(M)
    limit = np.broadcast_to(np.asarray(max_iter, dtype=np.int64), (M,))
    w = (phi @ y[:, :, None])[:, :, 0] + rho
    g = np.clip(w - y, ls, hs) - w
    r = np.abs(g).max(axis=1)
    todo = (r > tol) & (limit > 0)
    res[:] = r
    if not todo.any():
        return y, iters, res
    idx = np.flatnonzero(todo)
    P, st, rh, lo, hi, ya, ga, lim = phi[idx], step[idx], rho[idx], ls[idx], hs[idx], y[idx], g[idx], limit[idx]
    k = 0
    while True:
        ya = ya + st * ga
        k += 1
        w = (P @ ya[:, :, None])[:, :, 0] + rh
        ga = np.clip(w - ya, lo, hi) - w
        ra = np.abs(ga).max(axis=1)
        done = (ra <= tol) | (k >= lim)
        if done.any():
            fin = idx[done]
            y[fin] = ya[done]
            res[fin] = ra[done]
            iters[fin] = k
            keep = ~done
            if not keep.any():
                break
            idx = idx[keep]
            P, st, rh, lo, hi = P[keep], st[keep], rh[keep], lo[keep], hi[keep]
            ya, ga, lim = ya[keep], ga[keep], lim[keep]
    return y, iters, res


def gpnn_solve(f: GpnnFactors, r, l, h, y0, tol: float, max_iter: int, iterate=None):
    """Solve min 1/2 x'Hx + r'x, l <= Ax <= h for a batch; y0/y in unscaled units. iterate: the network's
    integrator, gpnn_iterate's signature (None: gpnn_iterate; kernels.gpnn_batch is its compiled twin).

    Returns x (M, n), y (M, m), iterations (M,), residual (M,) (scaled projection residual).
    """
    zeta = -(f.Hinv @ r[:, :, None])[:, :, 0]
    rho = (f.As @ zeta[:, :, None])[:, :, 0]
    y = np.zeros_like(rho) if y0 is None else y0 / f.d
    y, it, res = (iterate or gpnn_iterate)(f.phi, f.step, rho, l * f.d, h * f.d, y, tol, max_iter)
    x = zeta + (f.theta @ y[:, :, None])[:, :, 0]
    return x, y * f.d, it, res


def solve_gpnn(qp: QP, y0=None, tol: float = 1e-10, max_iter: int = 200000) -> Solution:
    """Factor and solve a batch with the GPNN; the Solution's residual is the full KKT residual."""
    f = gpnn_factor(qp.H, qp.A)
    x, y, it, res = gpnn_solve(f, qp.r, qp.l, qp.h, y0, tol, max_iter)
    return Solution(x, y, it, kkt_residual(qp, x, y), res <= tol)


def solve_exact(qp: QP) -> Solution:
    """Exact reference: DAQP (dual active-set, a maintained library) called once per QP."""
    import daqp

    M, m, n = qp.A.shape
    x = np.zeros((M, n))
    y = np.zeros((M, m))
    it = np.zeros(M, dtype=np.int64)
    ok = np.zeros(M, dtype=bool)
    big = 1e30
    sense = np.zeros(m, dtype=np.int32)
    for b in range(M):
        xs, _, flag, info = daqp.solve(
            np.ascontiguousarray(qp.H[b]), np.ascontiguousarray(qp.r[b]), np.ascontiguousarray(qp.A[b]),
            np.ascontiguousarray(np.minimum(qp.h[b], big)), np.ascontiguousarray(np.maximum(qp.l[b], -big)),
            sense.copy(), primal_tol=1e-12, dual_tol=1e-14)
        x[b] = xs
        y[b] = -np.asarray(info["lam"])
        it[b] = info.get("iterations", 0)
        ok[b] = flag > 0
    return Solution(x, y, it, kkt_residual(qp, x, y), ok)


def solve_enumerate(qp: QP) -> Solution:
    """Exact batched solver for the tiny QPs here: enumerate every active set of at most n rows
    (each at its lower or upper bound), solve its KKT system for the whole batch at once, keep the
    first candidate that is primal feasible with correct multiplier signs: H is positive definite, so
    that KKT point is the unique optimum (no objective comparison is needed). Exact up to rounding; cost
    grows combinatorially with n (fine for N_u <= 3)."""
    from itertools import combinations, product

    H, r, A, l, h = qp.H, qp.r, qp.A, qp.l, qp.h
    M, m, n = A.shape
    Hinv = np.linalg.inv(H)
    zeta = -(Hinv @ r[:, :, None])[:, :, 0]
    best_x = zeta.copy()
    best_y = np.zeros((M, m))
    Ax = (A @ zeta[:, :, None])[:, :, 0]
    tol = 1e-9 * (1.0 + np.abs(np.concatenate([l, h], 1)[np.isfinite(np.concatenate([l, h], 1))]).max(initial=1.0))
    found = ((Ax >= l - tol) & (Ax <= h + tol)).all(axis=1)      # the unconstrained optimum is feasible
    HAt = Hinv @ np.swapaxes(A, 1, 2)                        # (M, n, m)
    for k in range(1, n + 1):
        for combo in combinations(range(m), k):
            rows = list(combo)
            Aw = A[:, rows, :]                               # (M, k, n)
            G = Aw @ HAt[:, :, rows]                         # (M, k, k)
            det_ok = np.abs(np.linalg.det(G)) > 1e-12 * np.abs(G).max(axis=(1, 2)) ** k
            if not det_ok.any():
                continue
            Gs = np.where(det_ok[:, None, None], G, np.eye(k))
            Ginv = np.linalg.inv(Gs)
            Az = (Aw @ zeta[:, :, None])[:, :, 0]
            for sides in product((0, 1), repeat=k):
                b = np.stack([l[:, j] if s == 0 else h[:, j] for j, s in zip(rows, sides, strict=True)], 1)
                if not np.isfinite(b).any():
                    continue
                lam = (Ginv @ (b - Az)[:, :, None])[:, :, 0]           # x = zeta + H^-1 Aw' lam
                sign = np.array([1.0 if s == 0 else -1.0 for s in sides])
                x = zeta + (HAt[:, :, rows] @ lam[:, :, None])[:, :, 0]
                Ax = (A @ x[:, :, None])[:, :, 0]
                ok = ~found & det_ok & np.isfinite(b).all(1) & ((lam * sign) >= -tol).all(1)
                ok &= ((Ax >= l - tol) & (Ax <= h + tol)).all(axis=1)
                if ok.any():
                    best_x[ok] = x[ok]
                    yb = np.zeros((int(ok.sum()), m))
                    yb[:, rows] = lam[ok]
                    best_y[ok] = yb
                    found |= ok
    return Solution(best_x, best_y, np.zeros(M, dtype=np.int64), kkt_residual(qp, best_x, best_y), found)
