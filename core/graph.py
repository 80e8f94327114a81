"""Graph analysis of the communication topology: L, D, F = L + B, reachability from the leader.

A is (M, M) with A[i, j] > 0 when follower i receives from follower j (row = receiver); B is (M,).
"""
from __future__ import annotations

from collections import deque

import numpy as np


def laplacian(A: np.ndarray) -> np.ndarray:
    """L = D - A, with D = diag of in-degrees (row sums), (M, M)."""
    return np.diag(A.sum(axis=1)) - A


def pinned_laplacian(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """F = L + diag(B), (M, M)."""
    return laplacian(A) + np.diag(B)


def reachable_from_leader(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Boolean (M,): True where a directed path leader -> ... -> follower i exists."""
    M = len(B)
    seen = np.asarray(B) > 0
    queue = deque(np.flatnonzero(seen).tolist())
    listeners = [np.flatnonzero(A[:, j] > 0) for j in range(M)]   # who receives from j
    while queue:
        j = queue.popleft()
        for i in listeners[j]:
            if not seen[i]:
                seen[i] = True
                queue.append(i)
    return seen


def has_spanning_tree(A: np.ndarray, B: np.ndarray) -> bool:
    """A directed spanning tree rooted at the leader exists (then F is invertible, Lemma 1)."""
    return bool(reachable_from_leader(A, B).all())


def unreachable_followers(A: np.ndarray, B: np.ndarray) -> list[int]:
    """Followers (numbered 1..M) that the leader's information never reaches."""
    return [int(i) + 1 for i in np.flatnonzero(~reachable_from_leader(A, B))]


def f_eigenvalues(F: np.ndarray, max_size: int = 400) -> np.ndarray | None:
    """Eigenvalues of F sorted by real part; None for formations too large to be worth it."""
    if len(F) > max_size:
        return None
    ev = np.linalg.eigvals(F)
    return ev[np.lexsort((ev.imag, ev.real))]


def hops_from_leader(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Shortest number of hops from the leader to each follower (1 for pinned ones, -1 unreachable).
    Information crosses one hop per exchange round, so a plan exchange needs at least max(hops)
    rounds per period to become consistent."""
    M = len(B)
    hops = np.where(np.asarray(B) > 0, 1, -1)
    queue = deque(np.flatnonzero(hops == 1).tolist())
    listeners = [np.flatnonzero(A[:, j] > 0) for j in range(M)]
    while queue:
        j = queue.popleft()
        for i in listeners[j]:
            if hops[i] < 0:
                hops[i] = hops[j] + 1
                queue.append(i)
    return hops
