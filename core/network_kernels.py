"""The compiled lossy path (docs/NETWORK.md): an imperfect network's coordination rounds in kernels.coordinate.

An imperfect network's neighbour term is, per receiver i, sum over the follower links e = j -> i in use of
w_e * (Y_j if the link's message is fresh, else stale_e), stale_e fixed over the rounds
(core.network.Neighbours). That is kernels.coordinate's CSR sum over an extended broadcast: rows 0..M-1 are
the robots' broadcasts Y (updated every round), rows M + e the stale estimates (never updated, since the
kernel only writes rows < M). A fresh link reads column j, a stale one column M + e; summed in link order,
as scipy's CSR product in the numpy path does.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from . import kernels


def link_csr(dst: np.ndarray, col: np.ndarray, w: np.ndarray, M: int):
    """CSR arrays (indptr (M+1,), indices, weights) of the links e (row dst[e], column col[e], weight w[e]),
    in link order within each row (stable by receiver), as scipy builds Network.gather."""
    order = np.argsort(dst, kind="stable")
    indptr = np.zeros(M + 1, dtype=np.int64)
    np.cumsum(np.bincount(dst, minlength=M), out=indptr[1:])
    return indptr, np.ascontiguousarray(col[order], dtype=np.int64), np.ascontiguousarray(w[order], dtype=float)


def coordinate(solver, neigh, c, G, Y0, Wd, Y, rounds: int, exchange: bool, order=None):
    """SubSolver.coordinate over an imperfect network's neighbour term ``neigh`` (core.network.Neighbours):
    returns du (M, N_u), the last broadcast (M, p), rounds, last change, as Controller._coordinate. order:
    core.topo.Levels of the graph (the topological pass first; the links in use are a part of the graph)."""
    M = len(Y)
    Yx = np.concatenate([Y, neigh.stale]) if len(neigh.stale) else Y
    du, Ynew, nr, change = solver.coordinate(neigh.csr, c, G, Y0, Wd, Yx, rounds, exchange, order)
    return du, Ynew[:M], nr, change


def _spanning_tree(src, dst, up, M):
    """Whether the links up (E,) bool (src -> dst, sender M the leader) reach every robot from the leader."""
    seen = np.zeros(M + 1, dtype=np.bool_)
    seen[M] = True
    grew = True
    n = 1
    while grew:                        # relax the edges until nothing new is reached (E * depth, tiny graphs)
        grew = False
        for e in range(len(src)):
            if up[e] and seen[src[e]] and not seen[dst[e]]:
                seen[dst[e]] = True
                n += 1
                grew = True
    return n == M + 1


spanning_tree: Any = _spanning_tree
if kernels.HAVE_NUMBA:
    import numba
    spanning_tree = numba.njit(cache=True)(_spanning_tree)
