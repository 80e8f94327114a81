"""What a network's range does to a design's graph, in words (core.analysis.network_sentences uses it)."""
from __future__ import annotations

import numpy as np

from .graph import has_spanning_tree


def _link_names(src, dst, M) -> list[str]:
    name = [f"R{i + 1}" for i in range(M)] + ["L"]
    return [f"{name[a]}->{name[b]}" for a, b in zip(src, dst, strict=True)]


def _range_graph(sc, points, r):
    """Links (docs/NETWORK.md) longer than r at these positions (M+1, 2) (leader last): (names with lengths,
    whether the links within range still contain a spanning tree)."""
    from .network import links
    src, dst, _ = links(sc.A, sc.B)
    length = np.hypot(*(points[src] - points[dst]).T)
    far = length > r
    M = sc.M
    A_in = sc.A.copy()
    f = far & (src < M)
    A_in[dst[f], src[f]] = 0.0
    B_in = sc.B.copy()
    B_in[dst[far & (src == M)]] = 0.0
    names = [f"{n} ({x:.2g} m)" for n, x in zip(_link_names(src[far], dst[far], M), length[far], strict=True)]
    return names, has_spanning_tree(A_in, B_in), len(src)


def range_sentences(sc, r: float, stale_after: int) -> list[str]:
    """What a range of r metres does to the links at the start and once the formation has its shape (leader
    at the centre, followers at their offsets), and who hears a single in-neighbour (stale_after: periods a
    silent neighbour is dead-reckoned)."""
    out: list[str] = []
    start = np.vstack([sc.poses[:, :2], sc.leader_pose[None, :2]])
    names, tree, E = _range_graph(sc, start, r)
    if names:
        shown = ", ".join(names[:8]) + (" ..." if len(names) > 8 else "")
        out.append(f"Range {r:g} m: at the start {len(names)} of {E} links are out of range ({shown}); the "
                   "links in range " + ("still reach every follower from the leader." if tree else
                                        "do NOT contain a spanning tree: some followers start cut off."))
    else:
        out.append(f"Range {r:g} m: every link is in range at the start.")
    shape = np.vstack([sc.offsets, np.zeros((1, 2))])
    names, tree, _ = _range_graph(sc, shape, r)
    if names:
        shown = ", ".join(names[:8]) + (" ..." if len(names) > 8 else "")
        out.append(f"Range {r:g} m: in the formation's shape {len(names)} links are longer than the range "
                   f"({shown}) and stay down once it forms; without them the graph "
                   + ("still has a spanning tree." if tree else "has NO spanning tree: the formation cannot "
                                                                "hold together."))
    else:
        out.append(f"Range {r:g} m: in the formation's shape every link is within range.")
    single = single_listeners(sc)
    if single:
        out.append(f"Range {r:g} m: {', '.join(single)} each hear a single in-neighbour; if that link leaves "
                   f"the range (or is silent for more than {stale_after} periods) the follower is cut off "
                   "from the leader and stops until it hears it again (docs/NETWORK.md).")
    return out


def single_listeners(sc) -> list[str]:
    """The followers with exactly one in-link (a neighbour or the leader), as 'R3 <- R4' (1-based)."""
    M = sc.M
    src = [np.flatnonzero(sc.A[i] > 0).tolist() + ([M] if sc.B[i] > 0 else []) for i in range(M)]
    return [f"R{i + 1} <- {'L' if s[0] == M else f'R{s[0] + 1}'}" for i, s in enumerate(src) if len(s) == 1]
