"""Statistics of the living: which followers a run's final figures count, its failures and its cut-off
followers (docs/SCENARIO.md "A failed follower", docs/NETWORK.md "Cut off from the leader").

A follower that failed during the run stands where it stopped: the final errors, ``converged`` and the
settling times count only the followers alive at the end, and its stop is an event (listed with its
time), not a limit violation. A follower cut off from the leader (core.cutoff) is alive but stopped: its
consensus errors say nothing (nobody it hears reaches the leader), so no sample with a cut-off follower
counts as settled, and a run that ends with one has not converged.
"""
from __future__ import annotations

import numpy as np


def alive(result) -> np.ndarray | slice:
    """The followers alive at the end: indices (n,), or slice(None) when none failed (every array indexed
    with it is then the same, bit for bit)."""
    failed = getattr(getattr(result, "scenario", None), "failed", None)
    return slice(None) if failed is None else np.flatnonzero(~failed)


def failure_steps(result) -> dict[int, int]:
    """{follower (0-based): the step it failed at} for the followers failed at the end of the record."""
    sc = result.scenario
    failed, tl = getattr(sc, "failed", None), getattr(sc, "timeline", None)
    if failed is None or tl is None:
        return {}
    out: dict[int, int] = {}
    for c in tl.changes:
        if c.kind == "fail" and failed[c.data[0]] and c.data[0] not in out:
            out[c.data[0]] = c.k
    return out


def failures(result) -> list[dict]:
    """summary.json's "failed": [{"follower": i (1-based), "t": s}] in the order they failed."""
    T = result.scenario.T
    steps = sorted(failure_steps(result).items(), key=lambda kv: (kv[1], kv[0]))
    return [{"follower": i + 1, "t": round(k * T, 12)} for i, k in steps]


def exempt(result, shape: tuple[int, int]) -> np.ndarray | None:
    """(K, M) bool: the periods of each failed follower from its failure on (its stop is an event, not a
    limit violation); None without failures."""
    steps = failure_steps(result)
    if not steps:
        return None
    out = np.zeros(shape, dtype=bool)
    for i, k in steps.items():
        out[k:, i] = True
    return out


def cut_samples(result) -> np.ndarray | None:
    """(K+1,) bool: samples at which a follower alive at the end is cut off from the leader (sample k: the
    period k that starts there; the last sample: the last period); None: nobody ever cut off."""
    cut = getattr(result, "cut_off", None)
    if cut is None or not len(cut):
        return None
    any_cut = cut[:, alive(result)].any(axis=1)
    if not any_cut.any():
        return None
    return np.concatenate([any_cut, any_cut[-1:]])


def cut_off_status(t: np.ndarray, cut: np.ndarray) -> dict | None:
    """The followers cut off from the leader in the last period of a record, and since when: t (K+1,) s,
    cut (K, M) bool (Simulation.history("cut_off")). {"followers": [1-based], "since": [s], "steps": periods
    with anyone cut off, "text": "R4, R5 cut off from the leader since 20.0 s"}; None: nobody ever was."""
    cut = np.asarray(cut, bool)
    if not len(cut) or not cut.any():
        return None
    last = np.flatnonzero(cut[-1])
    since = []
    for i in last:
        off = np.flatnonzero(~cut[:, i])
        since.append(float(t[off[-1] + 1 if len(off) else 0]))
    groups: dict[float, list[int]] = {}
    for i, s in zip(last, since, strict=True):
        groups.setdefault(round(s, 9), []).append(int(i) + 1)
    text = "; ".join(", ".join(f"R{i}" for i in g) + f" cut off from the leader since {s:.1f} s"
                     for s, g in groups.items())
    return {"followers": [int(i) + 1 for i in last], "since": [round(s, 12) for s in since],
            "steps": int(cut.any(axis=1).sum()),
            "text": text or f"nobody cut off at the end ({int(cut.any(axis=1).sum())} periods with a follower cut off)"}
