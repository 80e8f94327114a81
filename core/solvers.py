"""QP solvers on a batch of robots' QPs: the GPNN (ours) and an exact reference (DAQP).

The GPNN follows NOTES item 10: the network state is the dual variable y (one neuron per constraint
row), integrated with explicit Euler,
    gamma dy/dt = K((phi - I) y + rho) - (phi y + rho),   x = zeta + theta y,
with theta = H^-1 A', phi = A H^-1 A', zeta = -H^-1 r, rho = A zeta and K the projection onto [l, h].
Rows are pre-scaled so that diag(phi) = 1 and the Euler step is 1 / lambda_max(phi).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .qp import QP, Solution, kkt_residual


@dataclass
class GpnnFactors:
    """Everything of a QP batch that does not depend on r, l, h: computed once per step."""
    Hinv: np.ndarray    # (M, n, n)
    d: np.ndarray       # (M, m) row scaling, A_s = d * A
    phi: np.ndarray     # (M, m, m) scaled A H^-1 A'
    theta: np.ndarray   # (M, n, m) H^-1 A_s'
    As: np.ndarray      # (M, m, n)
    step: np.ndarray    # (M,) Euler step


def gpnn_factor(H: np.ndarray, A: np.ndarray) -> GpnnFactors:
    Hinv = np.linalg.inv(H)
    HA = np.einsum("bij,bmj->bim", Hinv, A)            # H^-1 A'  (M, n, m)
    diag = np.einsum("bmi,bim->bm", A, HA)
    d = 1.0 / np.sqrt(np.maximum(diag, 1e-300))
    As = A * d[:, :, None]
    theta = HA * d[:, None, :]
    phi = np.einsum("bmi,bik->bmk", As, theta)
    lam = np.linalg.eigvalsh(phi)[:, -1]
    return GpnnFactors(Hinv, d, phi, theta, As, 1.0 / lam)


def gpnn_solve(f: GpnnFactors, r: np.ndarray, l: np.ndarray, h: np.ndarray, y0: np.ndarray | None,
               tol: float, max_iter: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the dual network of each robot until its own residual is below tol.

    Returns x (M, n), y (M, m) in unscaled units, iterations (M,), residual (M,), where the residual is
    max |K(w - y) - w| in scaled constraint units (zero exactly at a KKT point).
    """
    zeta = -np.einsum("bij,bj->bi", f.Hinv, r)
    rho = np.einsum("bmn,bn->bm", f.As, zeta)
    ls, hs = l * f.d, h * f.d
    y = np.zeros_like(rho) if y0 is None else y0 / f.d
    M = rho.shape[0]
    iters = np.zeros(M, dtype=np.int64)
    res = np.full(M, np.inf)
    idx = np.arange(M)
    phi, step, rho_a, l_a, h_a, y_a = f.phi, f.step[:, None], rho, ls, hs, y.copy()
    k = 0
    while idx.size:
        w = np.einsum("bmk,bk->bm", phi, y_a) + rho_a
        g = np.clip(w - y_a, l_a, h_a) - w
        r_a = np.abs(g).max(axis=1)
        done = r_a <= tol
        if k >= max_iter:
            done[:] = True
        if done.any():
            fin = idx[done]
            y[fin] = y_a[done]
            res[fin] = r_a[done]
            iters[fin] = k
            keep = ~done
            idx = idx[keep]
            if not idx.size:
                break
            phi, step, rho_a, l_a, h_a = phi[keep], step[keep], rho_a[keep], l_a[keep], h_a[keep]
            y_a, g = y_a[keep], g[keep]
        y_a = y_a + step * g
        k += 1
    x = zeta + np.einsum("bnm,bm->bn", f.theta, y)
    return x, y * f.d, iters, res


def solve_gpnn(qp: QP, y0=None, tol: float = 1e-10, max_iter: int = 200000) -> Solution:
    """Convenience: factor and solve a batch with the GPNN; residual is the full KKT residual."""
    f = gpnn_factor(qp.H, qp.A)
    x, y, it, res = gpnn_solve(f, qp.r, qp.l, qp.h, y0, tol, max_iter)
    return Solution(x, y, it, kkt_residual(qp, x, y), res <= tol)


def solve_exact(qp: QP) -> Solution:
    """Exact reference: DAQP (dual active-set) called once per QP."""
    import daqp

    M, m, n = qp.A.shape
    x = np.zeros((M, n))
    y = np.zeros((M, m))
    it = np.zeros(M, dtype=np.int64)
    ok = np.zeros(M, dtype=bool)
    big = 1e30
    for b in range(M):
        H = np.ascontiguousarray(qp.H[b])
        A = np.ascontiguousarray(qp.A[b])
        hi = np.ascontiguousarray(np.minimum(qp.h[b], big))
        lo = np.ascontiguousarray(np.maximum(qp.l[b], -big))
        sense = np.zeros(m, dtype=np.int32)
        xs, _, flag, info = daqp.solve(H, np.ascontiguousarray(qp.r[b]), A, hi, lo, sense,
                                       primal_tol=1e-12, dual_tol=1e-14)
        x[b] = xs
        y[b] = -np.asarray(info["lam"])
        it[b] = info.get("iterations", 0)
        ok[b] = flag > 0
    return Solution(x, y, it, kkt_residual(qp, x, y), ok)
