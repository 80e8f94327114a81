"""Section 3: one step's lateral QP batch from a real run, by our GPNN (warm, cold), the batched exact
enumeration, DAQP once per QP and OSQP (optional) against the exact solution."""
from __future__ import annotations

import numpy as np

from core.solvers import gpnn_factor, gpnn_solve, solve_enumerate

from .engine import capture_kernel_call, capture_step_batch
from .measure import _median_time

OSQP_MISSING = "(OSQP rows skipped: osqp is not installed; pip install -e '.[bench]' adds them)"


def qp_batch(repeats, step):
    """Section 3: one step's lateral QP batch by each solver; (rows with us per QP and max error, meta)."""
    try:
        import osqp
    except ImportError:        # an optional solver (the 'bench' extra): its rows are left out, with a note
        osqp = None

    from core import kernels

    sc, calls = capture_step_batch(step)
    qps = [sub.qp(ef) for sub, ef, _ in calls]
    warm = [y for _, _, y in calls]
    n_qp = sum(q.batch for q in qps)
    ref = [solve_enumerate(q) for q in qps]
    ex_x = np.concatenate([s.x for s in ref])
    active = float(np.mean(np.concatenate([(np.abs(s.y) > 1e-9).any(1) for s in ref])))
    rows = []

    def record(name, fn, reps=repeats):
        t, xs = _median_time(fn, reps)
        err = float(np.abs(np.concatenate(xs) - ex_x).max())
        rows.append({"solver": name, "us_per_qp": 1e6 * t / n_qp, "max_error": err})

    facs = [gpnn_factor(q.H, q.A) for q in qps]     # once per step in the closed loop (shared by rounds)

    def gpnn(warm_start):
        return [gpnn_solve(f, q.r, q.l, q.h, y if warm_start else None, sc.solver_tol, sc.max_iter)[0]
                for f, q, y in zip(facs, qps, warm, strict=True)]
    record("GPNN batched, warm (closed loop)", lambda: gpnn(True))
    record("GPNN batched, cold", lambda: gpnn(False))
    if kernels.HAVE_NUMBA:
        solver, args = capture_kernel_call(step)
        y0 = solver.y.copy()

        def kernel():
            solver.y = y0.copy()
            return [solver.coordinate(*args)[0]]
        t, xs = _median_time(kernel, repeats)
        rows.append({"solver": "GPNN compiled kernel, warm (closed loop: all rounds in one call)",
                     "us_per_qp": 1e6 * t / n_qp, "max_error": float(np.abs(xs[0] - ref[-1].x).max())})
    stacked = type(qps[0])(*(np.concatenate([getattr(q, k) for q in qps]) for k in ("H", "r", "A", "l", "h")))
    record("exact batched (enumeration, all rounds in one batch)", lambda: [solve_enumerate(stacked).x])

    record("DAQP, once per QP", lambda: _daqp_each(qps))
    meta = {"qps": n_qp, "rounds": len(qps), "active_fraction": active, "step": step}
    if osqp is None:
        meta["note"] = OSQP_MISSING
        return rows, meta
    record("OSQP default (set up once, updated)", _osqp_solver(osqp, qps, None))
    record("OSQP eps 1e-6 (set up once, updated)", _osqp_solver(osqp, qps, 1e-6))
    return rows, meta


def _daqp_each(qps):
    """The x of every QP of the batches qps, by DAQP one QP at a time."""
    import daqp
    out = []
    sense = np.zeros(qps[0].A.shape[1], dtype=np.int32)
    for q in qps:
        x = np.empty_like(q.r)
        for b in range(q.batch):
            x[b] = daqp.solve(q.H[b], q.r[b], q.A[b], np.minimum(q.h[b], 1e30), np.maximum(q.l[b], -1e30),
                              sense.copy())[0]
        out.append(x)
    return out


def _osqp_solver(osqp, qps, eps):
    """A function solving the batches qps by OSQP (the module osqp) at tolerance eps (None: OSQP's default):
    one OSQP object per robot, set up once; each QP is an update of q, l, u."""
    import scipy.sparse as sp
    M = qps[0].batch
    solvers = []
    for b in range(M):
        s = osqp.OSQP()
        s.setup(P=sp.csc_matrix(np.triu(qps[0].H[b])), q=qps[0].r[b], A=sp.csc_matrix(qps[0].A[b]),
                l=np.maximum(qps[0].l[b], -1e30), u=np.minimum(qps[0].h[b], 1e30), verbose=False,
                eps_abs=eps or 1e-3, eps_rel=eps or 1e-3, polishing=False)
        solvers.append(s)

    def run():
        out = []
        for q in qps:
            x = np.empty_like(q.r)
            for b, s in enumerate(solvers):
                s.update(q=q.r[b], l=np.maximum(q.l[b], -1e30), u=np.minimum(q.h[b], 1e30))
                x[b] = s.solve().x
            out.append(x)
        return out
    return run
