"""Topological coordination order (issue 25 item 3): on an acyclic graph the exchange scheme's fixed point
in one pass.

With 'exchange' every follower re-solves its QP with its in-neighbours' latest plans until no plan changes
(NOTES, coordination schemes). Jacobi rounds (every robot reads the previous round's plans) carry
information one hop per round, so a chain of M needs about M rounds. On an acyclic graph the followers can
instead be solved in topological order from the leader, level by level: level 0 has no in-neighbour among
the followers (only the leader, or nobody), level l only in-neighbours of levels < l. A robot of level l
then uses plans of this pass that no later solve changes: after one pass every plan is the response to
the final plans of its in-neighbours, which is the Jacobi rounds' fixed point Y = F(Y).

``coordination.order``: 'jacobi' (the rounds, the default), 'topological' (the pass; the preset's graph
must be acyclic) or 'auto' (the pass where the graph is acyclic, the rounds where it has a cycle). A
phase whose graph has a cycle (an edge event) keeps the rounds either way. After the pass the usual
Jacobi rounds follow, starting from its plans: they check the consistency with the scheme's own stopping
rule (normally one round: the change is at the solver's tolerance) and finish it if the GPNN's
warm-start left a plan off by more than coordination.tol.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ORDERS = ("jacobi", "topological", "auto")


@dataclass(frozen=True)
class Levels:
    """The followers in topological order: order (M,) int64 robot indices, level by level; starts (L + 1,)
    int64, level l is order[starts[l]:starts[l + 1]]."""
    order: np.ndarray
    starts: np.ndarray

    def groups(self) -> list[np.ndarray]:
        """Each level's robot indices, first to last (for the numpy reference, one batch per level)."""
        return [self.order[a:b] for a, b in zip(self.starts[:-1], self.starts[1:], strict=True)]


def levels(A: np.ndarray) -> Levels | None:
    """Kahn's algorithm over A (M, M), A[i, j] != 0 when follower i receives from follower j: the levels,
    or None when the graph has a cycle (self-loops count as cycles). One numpy step per level."""
    E = np.asarray(A) != 0
    M = len(E)
    indeg = E.sum(axis=1)
    left = np.ones(M, dtype=bool)
    order, starts = [], [0]
    while left.any():
        ready = np.flatnonzero(left & (indeg == 0))
        if not len(ready):
            return None
        left[ready] = False
        indeg = indeg - E[:, ready].sum(axis=1)
        order.append(ready)
        starts.append(starts[-1] + len(ready))
    return Levels(np.concatenate(order).astype(np.int64) if order else np.zeros(0, np.int64),
                  np.array(starts, dtype=np.int64))


def order_errors(A) -> list[str]:
    """The preset's complaint about coordination.order = 'topological' on the graph A (nested lists, row =
    receiver): one message if it has a cycle, else none."""
    if levels(np.array(A, dtype=float).reshape(len(A), -1)) is not None:
        return []
    return ["coordination.order: 'topological' needs an acyclic graph among the followers, and this graph has "
            "a cycle; use 'auto' (the topological pass where the graph allows it, the rounds on a cycle) or "
            "'jacobi'"]


def plan_levels(order: str | None, A: np.ndarray) -> Levels | None:
    """The levels the coordination rounds use: None for the Jacobi rounds ('jacobi' or None, or a graph
    with a cycle)."""
    if order in (None, "jacobi"):
        return None
    return levels(A)


def level_pass(solver, neigh, c, G, Y0, Wd, Y, lv: Levels):
    """The numpy reference of the topological pass: each level solved as one batch (SubSolver.solve on
    its rows) with e_free = c - (sum_j a_ij Y_j) @ G, its broadcast Y0 + Wd du written into Y before the
    next level reads it. c (M, q), G (p, q), Y0 (M, p), Wd (M, p, N_u), Y (M, p) the broadcast so far;
    neigh: Y -> (M, q) the neighbour sum. Returns du (M, N_u) and the broadcast (M, p)."""
    Y = np.array(Y, dtype=float)
    du = np.zeros((len(Y0), Wd.shape[2]))
    for rows in lv.groups():
        d = solver.solve(c[rows] - neigh(Y)[rows] @ G, rows=rows)
        du[rows] = d
        Y[rows] = Y0[rows] + (Wd[rows] @ d[:, :, None])[:, :, 0]
    return du, Y
