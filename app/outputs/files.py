"""Writers for a run's files: summary.json, trajectory.csv and, with an imperfect network, links.csv
(atomic: temp file, then rename).

trajectory.csv has one row per (time, robot): robot ``L`` (the leader) first, then ``R1``..``RM``.
Columns ``t,robot,x,y,theta,v,omega,e1,e2_z2,e2_z3`` in s, m, m, rad, m/s, rad/s, rad, m, m.
``v, omega`` are the inputs applied from ``t`` on (empty in the last time row); the leader's error
columns are empty. theta is continuous (not wrapped), as the engine keeps it.
"""
from __future__ import annotations

import json
import math
import os
import re

import numpy as np

from core.preset_io import atomic_write
from core.timeline import leader_twist

CSV_HEADER = "t,robot,x,y,theta,v,omega,e1,e2_z2,e2_z3"
_NONFINITE = re.compile(r"(?<=,)(?:nan|-?inf)(?=[,\n])")
SUMMARY_NAME = "summary.json"
TRAJECTORY_NAME = "trajectory.csv"
LINKS_NAME = "links.csv"          # only with an imperfect network (preset section "network")
LINKS_HEADER = "sender,receiver,sent,delivered,lost"
MESSAGES_NAME = "messages.csv"    # per period and link, only with an imperfect network (docs/NETWORK.md)
MESSAGES_HEADER = "period,t,sender,receiver,delivered,out_of_range,age,in_use"


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def write_file(path, data: bytes | str) -> None:
    """atomic_write, then the usual permissions (mkstemp's temporary files are private, 0600)."""
    atomic_write(path, data)
    try:
        os.chmod(path, 0o666 & ~_umask())
    except OSError:
        pass


def json_safe(obj):
    """A copy of obj with NaN/inf turned into None and numpy scalars/arrays into Python values."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, complex):
        return [json_safe(obj.real), json_safe(obj.imag)]
    return obj


def summary_text(summary: dict) -> str:
    """summary.json's text: the summary made JSON-safe (NaN/inf as null), indented."""
    return json.dumps(json_safe(summary), indent=2, allow_nan=False) + "\n"


def write_summary(path, summary: dict) -> None:
    """Write summary_text(summary) to path atomically."""
    write_file(path, summary_text(summary))


def trajectory_table(result) -> tuple[np.ndarray, np.ndarray]:
    """(values (K+1, M+1, 9) float with NaN for empty cells, robot names (M+1,)).

    Value columns: t, x, y, theta, v, omega, e1, e2_z2, e2_z3; robot axis: leader, R1..RM.
    """
    sc = result.scenario
    K1 = len(result.t)
    M = result.poses.shape[1]
    K = result.steps
    vals = np.full((K1, M + 1, 9), np.nan)
    vals[:, :, 0] = result.t[:, None]
    vals[:, 0, 1:4] = result.leader
    vals[:, 1:, 1:4] = result.poses
    vals[:K, 0, 4], vals[:K, 0, 5] = leader_twist(sc, K, result.t[0])     # the schedule's twist when it has one
    vals[:K, 1:, 4] = result.v
    vals[:K, 1:, 5] = result.omega
    vals[:, 1:, 6] = result.e1
    vals[:, 1:, 7:9] = result.e2
    names = np.array(["L"] + [f"R{i}" for i in range(1, M + 1)], dtype=object)
    return vals, names


def trajectory_csv(result, digits: int = 10) -> str:
    """The trajectory.csv text, formatted in one vectorised pass (1000 robots x 300 steps: ~1 s)."""
    vals, names = trajectory_table(result)
    K1, R, _ = vals.shape
    n = K1 * R
    flat = vals.reshape(n, 9)
    bad = ~np.isfinite(flat)
    g = f"%.{digits}g"
    rest = ",".join([g] * 8)
    # The robot names are baked into one time block's row formats (names hold no '%').
    block = "".join(f"{g},{name},{rest}\n" for name in names)
    text = (block * K1) % tuple(flat.ravel().tolist())
    if bad.any():
        # %g renders NaN/inf as 'nan'/'inf'/'-inf': blank those whole cells.
        text = _NONFINITE.sub("", text)
    return CSV_HEADER + "\n" + text


def write_trajectory(path, result) -> None:
    """Write the run's trajectory.csv (see the module docstring) to path atomically."""
    write_file(path, trajectory_csv(result))


def links_csv(result) -> str | None:
    """links.csv: one row per directed link (sender, receiver: L, R1..RM; counts over the run), or None
    when the run had a perfect network."""
    if result.network is None:
        return None
    return LINKS_HEADER + "\n" + "".join(f"{a},{b},{n},{d},{lost}\n" for a, b, n, d, lost in result.network["links"])


def messages_csv(result) -> str | None:
    """messages.csv: one row per period and directed link, what happened to that period's message and how
    old the information the receiver used was (core.network.message_rows); None with a perfect network."""
    if result.network is None:
        return None
    from core.network import message_rows
    T, t0 = result.scenario.T, float(result.t[0]) if len(result.t) else 0.0
    rows = "".join(f"{k},{t0 + k * T:.10g},{a},{b},{d},{o},{age},{u}\n"
                   for k, a, b, d, o, age, u in message_rows(result.network.get("log", []), result.scenario.M))
    return MESSAGES_HEADER + "\n" + rows


def write_links(path, result) -> bool:
    """Write links.csv to path, and messages.csv beside it, atomically if the run had an imperfect network;
    whether they were written."""
    text = links_csv(result)
    if text is not None:
        write_file(path, text)
        write_file(os.path.join(os.path.dirname(os.fspath(path)), MESSAGES_NAME), messages_csv(result) or "")
    return text is not None
