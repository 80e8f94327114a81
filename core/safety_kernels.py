"""Compiled (numba) twins of the joint safety filter's bookkeeping (core.safety_joint): at 100 followers
numpy's per-call overhead, not the arithmetic, set the filter's cost. Integer results only, so each twin
gives exactly its numpy reference's answer (tests compare them on random graphs)."""
from __future__ import annotations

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


labels = rank = None
if HAVE_NUMBA:
    import numba
    labels = numba.njit(cache=True)(_labels)
    rank = numba.njit(cache=True)(_rank)
