"""Cut off from the leader (docs/NETWORK.md, "Cut off from the leader").

A follower is **cut off** in a period when it has reached the leader before in the run (a directed path
L -> ... -> i over the links it uses) and has no such path now: a failure took its only path, an edge or
pin event removed it, or over an imperfect network its links went silent (older than ``stale_after``) or
out of range. A cut-off follower ignores its QPs and slows to a stop within its limits: omega moves to 0
by at most domega_max a period, u2 towards the value that makes v = 0 by at most dv_max, and holds there
until a path comes back; then its controller resumes from that memory. Followers that never reached the
leader (a design without a spanning tree) are left to the design, as before.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order


def reached(src: np.ndarray, dst: np.ndarray, up: np.ndarray, M: int) -> np.ndarray:
    """(M,) bool: the followers with a directed path from the leader (node M) over the links src -> dst
    (E,) that are up (E,) bool."""
    G = csr_matrix((np.ones(int(up.sum())), (src[up], dst[up])), shape=(M + 1, M + 1))
    out = np.zeros(M + 1, dtype=bool)
    out[breadth_first_order(G, M, directed=True, return_predecessors=False)] = True
    return out[:M]


def brake(u2_prev: np.ndarray, omega_prev: np.ndarray, z3: np.ndarray, alpha: float, dv_max: float,
          domega_max: float) -> tuple[np.ndarray, np.ndarray]:
    """One period of the stop, per follower (all (n,)): omega rad/s towards 0 by at most domega_max, u2 m/s
    towards -(1 + alpha^2) omega z3 (the u2 of v = 0 at this z3, m) by at most dv_max. Returns (u2, omega)."""
    omega = omega_prev - np.clip(omega_prev, -domega_max, domega_max)
    target = -(1.0 + alpha * alpha) * omega * z3
    return u2_prev + np.clip(target - u2_prev, -dv_max, dv_max), omega


class CutOff:
    """Which followers are cut off, period by period: ``update(reach, failed)`` with this period's
    reachability (M,) bool; ``cut`` (M,) bool is then the period's cut-off followers (failed ones excluded)."""

    def __init__(self, M: int):
        self.ever = np.zeros(M, dtype=bool)      # reached the leader in some period so far
        self.cut = np.zeros(M, dtype=bool)

    def update(self, reach: np.ndarray, failed: np.ndarray | None) -> np.ndarray:
        """This period's cut-off followers (M,) bool."""
        cut = self.ever & ~reach
        if failed is not None:
            cut &= ~failed
        self.ever |= reach
        self.cut = cut
        return cut
