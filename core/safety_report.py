"""Findings about bodies beyond the contacts themselves (docs/SAFETY.md): overlaps at the start, told apart
from contacts that begin during the run and with the fix; design checks before a run; the clusters whose
joint safety QP needed slack.

A pair in contact at t = 0 is a fault of the design (its starts), not of the filter: no speed can separate
two bodies that already overlap before the first period. Every such pair is named with the distance its
robot must move, 2 r - d (robot pairs) or r_obstacle + r - d (a robot on an obstacle), rounded up to the mm.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from .safety import Contacts, positions, robot_name


def _up_mm(x: float) -> float:
    """x m rounded up to the next mm (a fix that is enough, not one that falls 0.4 mm short)."""
    return math.ceil(round(x * 1000.0, 6)) / 1000.0


def _mover(i: int, j: int, M: int) -> tuple[int, int]:
    """Which robot of a pair the fix moves: a follower rather than the leader, else the later one."""
    return (i, j) if j == M else (j, i)


def overlaps(P0: np.ndarray, r: float, centers: np.ndarray, radii: np.ndarray, M: int) -> list[dict]:
    """Every overlap at one sample, P0 (M + 1, 2) the centres (leader last): dicts with 'robots' (names),
    'distance' (centres, m), 'move' (m, rounded up to the mm) and 'fix' in words."""
    out = []
    if len(P0) > 1:
        for i, j in sorted(map(tuple, cKDTree(P0).query_pairs(2 * r, output_type="ndarray").tolist())):
            d = float(np.hypot(*(P0[i] - P0[j])))
            if d >= 2 * r:
                continue
            a, b = _mover(int(i), int(j), M)
            move = _up_mm(2 * r - d)
            out.append({"robots": [robot_name(int(i), M), robot_name(int(j), M)], "distance": d, "move": move,
                        "fix": f"move {robot_name(a, M)}'s start at least {move:.3f} m away from {robot_name(b, M)}"})
    if len(radii):
        gap = np.hypot(*(P0[:, None, :] - centers[None]).transpose(2, 0, 1)) - radii - r   # (M + 1, K)
        for i, o in zip(*np.nonzero(gap < 0), strict=True):
            move = _up_mm(-float(gap[i, o]))
            who = robot_name(int(i), M)
            fix = (f"move {who}'s start at least {move:.3f} m away from obstacle {o + 1}" if i < M else
                   f"move obstacle {o + 1} at least {move:.3f} m away from the leader's start")
            out.append({"robots": [who, f"obstacle {o + 1}"], "distance": float(gap[i, o] + radii[o] + r),
                        "move": move, "fix": fix})
    return out


def start_block(c: Contacts, P0: np.ndarray, spec) -> dict:
    """summary.json's safety keys on the start: 'start_contacts' (overlaps at t = 0, see overlaps),
    'new_collisions' and 'new_obstacle_hits' (pairs whose contact begins after t = 0)."""
    start = [] if spec is None else overlaps(P0, spec.radius, spec.centers, spec.radii, c.M)
    return {"start_contacts": start,
            "new_collisions": sum(1 for k in c.pairs.values() if k > 0),
            "new_obstacle_hits": sum(1 for k in c.hits.values() if k > 0)}


def start_text(c: Contacts, block: dict) -> str:
    """The contacts in words, the start's overlaps apart (Contacts.text when there are none): 'no contact
    begins during the run (...); in contact at the start: R45 and the leader (move R45's start at least
    0.055 m away from the leader)', or 'CONTACT: R2 and R7 touch at 0.30 s (the first that begins during
    the run); ...'."""
    start = block["start_contacts"]
    if not start:
        return c.text()
    first = start[0]
    more = f" and {len(start) - 1} more" if len(start) > 1 else ""
    d = c.pair_distance[1:].min(initial=np.inf)
    closest = f"closest approach after the start {d:.3f} m between centres" if np.isfinite(d) else "one robot"
    events = [(k, f"{robot_name(i, c.M)} and {robot_name(j, c.M)} touch") for (i, j), k in c.pairs.items() if k]
    events += [(k, f"{robot_name(i, c.M)} touches obstacle {o + 1}") for (i, o), k in c.hits.items() if k]
    if events:
        k, words = min(events)
        head = (f"CONTACT: {words} at {float(c.t[k]):.2f} s, the first that begins during the run; "
                f"{len(events)} begin during the run ({closest})")
    else:
        head = f"no contact begins during the run (radius {c.radius:g} m; {closest})"
    return f"{head}; in contact at the start: {' and '.join(first['robots'])} ({first['fix']}){more}"


def _periods(result, mask) -> list[dict]:
    """The first 10 periods of mask (K, M) bool with any follower set: t (s) and the followers' names."""
    M = result.scenario.M
    return [{"t": float(result.t[k]), "robots": [robot_name(int(i), M) for i in np.flatnonzero(mask[k])]}
            for k in np.flatnonzero(mask.any(axis=1))[:10]]


def slack_block(result) -> dict:
    """The avoidance block's keys on slack: 'slack_robots' (names of every follower that was in a cluster
    whose joint QP needed slack), 'slack_clusters' (the first 10 such periods: t s and robots), and
    'plan_at_limits' (the periods where one of those robots' own NMPC plan sat at a speed limit: the plan,
    not the filter, left no way apart) with 'plan_at_limits_steps' (how many)."""
    slacked = getattr(result, "slacked", None)
    if slacked is None or not len(slacked):
        return {"slack_robots": [], "slack_clusters": [], "plan_at_limits": [], "plan_at_limits_steps": 0}
    limited = getattr(result, "plan_limited", None)
    limited = np.zeros_like(slacked) if limited is None else limited
    M = result.scenario.M
    return {"slack_robots": [robot_name(int(i), M) for i in np.flatnonzero(slacked.any(axis=0))],
            "slack_clusters": _periods(result, slacked), "plan_at_limits": _periods(result, limited),
            "plan_at_limits_steps": int(limited.any(axis=1).sum())}


def plan_text(a: dict) -> str:
    """The plan-at-limits finding in words ('' when none)."""
    first = (a.get("plan_at_limits") or [None])[0]
    if first is None:
        return ""
    who = ", ".join(first["robots"][:6]) + (" ..." if len(first["robots"]) > 6 else "")
    return (f"; the NMPC's own plan sat at the speed limits in {a['plan_at_limits_steps']} of the steps that "
            f"needed slack (first {who} at {first['t']:.2f} s): there the plan, not the filter, left no way apart")


def design_warnings(sc) -> list[str]:
    """Problems a safety section makes visible before any run: slots closer than 2 r (the formation cannot
    be held), the leader's own path through an obstacle, robots that start in contact (with the fix)."""
    spec = getattr(sc, "safety", None)
    if spec is None:
        return []
    r = spec.radius
    out = []
    slots = np.vstack([sc.offsets, np.zeros((1, 2))])              # the leader's slot is the origin
    M = sc.M
    if len(slots) > 1:
        tree = cKDTree(slots)
        close = tree.query_pairs(2 * r, output_type="ndarray")
        if len(close):
            i, j = close[0]
            d = float(np.hypot(*(slots[i] - slots[j])))
            out.append(f"Bodies: the slots of {robot_name(int(i), M)} and {robot_name(int(j), M)} are {d:.3f} m "
                       f"apart, less than 2 r = {2 * r:g} m: that formation cannot be held without contact "
                       f"({len(close)} pair{'s' if len(close) > 1 else ''} of slots too close). Spread the pattern.")
    start = overlaps(positions(sc.poses, sc.leader_pose), r, spec.centers, spec.radii, M)
    if start:
        first = start[0]
        more = f" ({len(start)} overlaps at the start)" if len(start) > 1 else ""
        out.append(f"Bodies: {' and '.join(first['robots'])} start in contact (centres {first['distance']:.3f} m "
                   f"apart){more}: {first['fix']}. Contacts at t = 0 are reported apart from the run's.")
    if len(spec.radii):
        path = sc.leader_path()
        gap = np.hypot(*(path[:, None, :2] - spec.centers[None]).transpose(2, 0, 1)) - spec.radii - r
        k, o = np.unravel_index(int(np.argmin(gap)), gap.shape)
        if gap[k, o] < 0:
            out.append(f"Obstacles: the leader's own path runs through obstacle {o + 1} (at t = {k * sc.T:.1f} s); "
                       "the leader does not avoid, so it will touch it. Move the obstacle off the leader's path.")
    return out
