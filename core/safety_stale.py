"""Contacts that came from stale information on an imperfect network (issue 21, item 4; docs/SAFETY.md).

The safety filter itself reads nothing stale: positions are sensed and every robot's planned (v, omega)
for the period is broadcast locally (docs/SAFETY.md, "Information model"). What is stale under loss is the
plan it filters: a follower whose NMPC solved on dead-reckoned neighbours (a message older than the
period) can plan a speed that the filter, within the speed limits, cannot make safe. A contact that begins
at sample k is counted as **from stale information** when a follower of the pair used a message older
than the period in period k - 1, the period that produced the contact.

Only a run over an imperfect network (core.network) that kept its per-period log has these counts.
"""
from __future__ import annotations

import numpy as np

from .safety import Contacts, robot_name


def message_ages(log: list, K: int, M: int) -> np.ndarray:
    """The oldest message (periods; 0: all fresh) each follower used in each period, (K, M) int, from the
    network's per-period log (core.network: rows (k, src, dst, delivered, out_of_range, age, known))."""
    ages = np.zeros((K, M), dtype=np.int64)
    for k, _src, dst, _deliv, _oor, age, _known in log:
        if 0 <= k < K and len(dst):
            np.maximum.at(ages[k], np.asarray(dst, dtype=np.intp), np.asarray(age, dtype=np.int64))
    return ages


def stale_contacts(c: Contacts, ages: np.ndarray) -> list[dict]:
    """The contacts (robot pairs and robot-obstacle pairs) that begin during the run, at sample k > 0, while
    a follower involved planned on a stale message in period k - 1: dicts 'robots' (names), 't' (s, the
    contact's first sample), 'age' (periods, the oldest message of the followers involved), earliest first.
    ages: message_ages (K, M)."""
    M = c.M
    found = []
    events = [((i, j), k) for (i, j), k in c.pairs.items()] + [((i, -1 - o), k) for (i, o), k in c.hits.items()]
    for (i, j), k in events:
        if not 0 < k <= len(ages):
            continue
        who = [r for r in (i, j) if 0 <= r < M]          # the followers of the pair (not the leader, obstacles)
        age = int(ages[k - 1, who].max(initial=0))
        if age > 0:
            other = robot_name(j, M) if j >= 0 else f"obstacle {-j}"
            found.append({"robots": [robot_name(i, M), other], "t": float(c.t[k]), "age": age})
    return sorted(found, key=lambda d: (d["t"], d["robots"]))


def stale_block(result, c: Contacts) -> dict:
    """summary.json's safety keys for an imperfect network: 'stale_contacts' (how many contacts began after
    a stale plan) and 'stale_contact_list' (the first 10, stale_contacts). {} with a perfect network, without
    a safety section or in a windowed run without the network's log: those summaries are unchanged."""
    net = getattr(result, "network", None)
    if net is None or not net.get("log") or result.scenario.safety is None:
        return {}
    K, M = np.asarray(result.v).reshape(-1, c.M).shape[0], c.M
    found = stale_contacts(c, message_ages(net["log"], K, M))
    return {"stale_contacts": len(found), "stale_contact_list": found[:10]}


def stale_text(s: dict) -> str:
    """The stale-information finding in words ('' without it)."""
    n = s.get("stale_contacts")
    if not n:
        return ""
    first = s["stale_contact_list"][0]
    return (f"; {n} contact{'' if n == 1 else 's'} began after a plan made on stale messages (first "
            f"{' and '.join(first['robots'])} at {first['t']:.2f} s, a message {first['age']} periods old)")
