"""Design edits for the browser designer, as pure functions on presets (no viser here).

Every edit takes the current ``core.Preset``, builds a new preset dict and validates it with
``validate`` (core.parse_preset plus the browser's limits). On a problem ``core.PresetError`` is
raised with 'field: problem' lines and the caller keeps its old design unchanged.
Followers are numbered 1..M in every message; arrays are 0-based.
"""
from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np

from core import Preset, PresetError, parse_preset
from core.limits import GUI_MAX_FOLLOWERS, GUI_MAX_STEPS, GUI_MAX_UPLOAD_BYTES

from ..paths import default_preset, presets_dir

DEFAULT_PRESET = default_preset()


def to_dict(preset: Preset) -> dict:
    """The preset as its JSON dict (unset optional fields left out)."""
    return preset.model_dump(mode="json", exclude_none=True)


def get_field(p: Preset, path: str) -> object:
    """The value at a dotted path ('mpc.R'), None where the preset leaves it out."""
    node: object = to_dict(p)
    for k in path.split("."):
        if not isinstance(node, dict) or k not in node:
            return None
        node = node[k]
    return node


def gui_limit_errors(p: Preset) -> list[str]:
    """The browser's limits a preset exceeds (followers, steps), as 'field: problem' lines."""
    errs = []
    M = len(p.followers)
    if M > GUI_MAX_FOLLOWERS:
        errs.append(f"followers: {M} followers; the browser designer allows at most {GUI_MAX_FOLLOWERS}")
    steps = p.duration / p.mpc.T
    if steps > GUI_MAX_STEPS + 1e-9:
        errs.append(f"duration: {p.duration:g} s at T = {p.mpc.T:g} s is {steps:.0f} steps; "
                    f"the browser designer allows at most {GUI_MAX_STEPS}")
    return errs


def validate(data) -> Preset:
    """core.parse_preset plus the browser limits; raises PresetError."""
    p = parse_preset(data)
    errs = gui_limit_errors(p)
    if errs:
        raise PresetError(errs)
    return p


def parse_upload(content: bytes) -> Preset:
    """An uploaded file: size limit, then validate."""
    if len(content) > GUI_MAX_UPLOAD_BYTES:
        raise PresetError([f"file: {len(content)} bytes is larger than the upload limit of "
                           f"{GUI_MAX_UPLOAD_BYTES} bytes"])
    return validate(bytes(content))


def adjacency(p: Preset) -> np.ndarray:
    """The preset's adjacency matrix A (M, M) as an array (A[i, j] > 0: i receives from j)."""
    M = len(p.followers)
    return np.array(p.adjacency(), dtype=float).reshape(M, M)


def _num(x: float):
    """Keep integers as ints in the JSON (0/1 entries stay tidy)."""
    x = float(x)
    return int(x) if x.is_integer() and abs(x) < 1e15 else x


def _with_graph(d: dict, A: np.ndarray, B: np.ndarray) -> dict:
    d["graph"] = {"A": [[_num(a) for a in row] for row in np.asarray(A)],
                  "B": [_num(b) for b in np.asarray(B)]}
    return d


def edit(p: Preset, fn) -> Preset:
    """Apply fn(dict) (mutating or returning a dict) to a deep copy of the preset; validate."""
    d = copy.deepcopy(to_dict(p))
    out = fn(d)
    return validate(d if out is None else out)


# ---------------------------------------------------------------- single-field edits

def set_field(p: Preset, path: str, value) -> Preset:
    """path like 'mpc.R' or 'leader.v' or 'duration'; value None leaves an optional field out."""
    def fn(d):
        keys = path.split(".")
        node = d
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        if value is None:
            node.pop(keys[-1], None)
        else:
            node[keys[-1]] = value
    return edit(p, fn)


# ---------------------------------------------------------------- bodies and obstacles

DEFAULT_BODY = 0.05        # m, the body radius when bodies are switched on
DEFAULT_OBSTACLE = 0.1     # m, a new obstacle's radius


def set_bodies(p: Preset, radius: float | None) -> Preset:
    """Bodies of radius m (keeping the section's other settings), or none (None: the section removed)."""
    def fn(d):
        if radius is None:
            d.pop("safety", None)
        else:
            d.setdefault("safety", {})["radius"] = float(radius)
    return edit(p, fn)


def _obstacles(d: dict) -> list:
    if "safety" not in d:
        raise PresetError(["safety: switch bodies on first (a body radius), then add obstacles"])
    return d["safety"].setdefault("obstacles", [])


def add_obstacle(p: Preset, xy, radius: float = DEFAULT_OBSTACLE) -> Preset:
    """A new obstacle of radius m at xy m (bodies are switched on if they were off)."""
    def fn(d):
        d.setdefault("safety", {"radius": DEFAULT_BODY})
        _obstacles(d).append({"center": [float(xy[0]), float(xy[1])], "radius": float(radius)})
    return edit(p, fn)


def remove_obstacle(p: Preset, k: int) -> Preset:
    """Obstacle k (0-based) removed."""
    def fn(d):
        obs = _obstacles(d)
        if not 0 <= k < len(obs):
            raise PresetError([f"safety.obstacles: there is no obstacle {k + 1}"])
        del obs[k]
    return edit(p, fn)


def set_obstacle(p: Preset, k: int, xy=None, radius: float | None = None) -> Preset:
    """Obstacle k (0-based) moved to xy m and / or resized to radius m."""
    def fn(d):
        obs = _obstacles(d)
        if not 0 <= k < len(obs):
            raise PresetError([f"safety.obstacles: there is no obstacle {k + 1}"])
        if xy is not None:
            obs[k]["center"] = [float(xy[0]), float(xy[1])]
        if radius is not None:
            obs[k]["radius"] = float(radius)
    return edit(p, fn)


def obstacle_count(p: Preset) -> int:
    """How many obstacles the design has."""
    return 0 if p.safety is None else len(p.safety.obstacles)


def set_offset(p: Preset, i: int, xy) -> Preset:
    """Follower i's slot (0-based) at xy = (p_x, p_y) m from the leader."""
    def fn(d):
        d["followers"][i]["offset"] = [float(xy[0]), float(xy[1])]
    return edit(p, fn)


def set_start_xy(p: Preset, i: int | None, xy) -> Preset:
    """i = None: the leader."""
    def fn(d):
        node = d["leader"] if i is None else d["followers"][i]
        node["pose"] = [float(xy[0]), float(xy[1]), float(node["pose"][2])]
    return edit(p, fn)


def set_start_heading(p: Preset, i: int | None, theta: float) -> Preset:
    """The start heading theta (rad) of follower i, or of the leader (i None)."""
    def fn(d):
        node = d["leader"] if i is None else d["followers"][i]
        node["pose"] = [float(node["pose"][0]), float(node["pose"][1]), float(theta)]
    return edit(p, fn)


# ---------------------------------------------------------------- graph edits

def _follower(p: Preset, i: int) -> None:
    if not 0 <= i < len(p.followers):
        raise PresetError([f"graph: there is no R{i + 1} (followers are R1..R{len(p.followers)})"])


def toggle_edge(p: Preset, i: int, j: int) -> Preset:
    """Follower i (receiver, 0-based) listens to j, or stops listening."""
    _follower(p, i)
    _follower(p, j)
    if i == j:
        raise PresetError([f"graph.A.{i}.{j}: a robot does not listen to itself (R{i + 1})"])
    A = adjacency(p)
    A[i, j] = 0.0 if A[i, j] > 0 else 1.0
    return edit(p, lambda d: _with_graph(d, A, np.array(p.graph.B, float)))


def toggle_pin(p: Preset, i: int) -> Preset:
    """The leader pins follower i (0-based), or stops."""
    _follower(p, i)
    B = np.array(p.graph.B, float)
    B[i] = 0.0 if B[i] > 0 else 1.0
    return edit(p, lambda d: _with_graph(d, adjacency(p), B))


TOPOLOGIES = ("Chain", "Ring", "Complete", "Star")


def topology(M: int, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of a named topology. Chain: leader -> R1 -> R2 -> ...; Ring: the chain closed
    (R_M -> R1), leader pins R1; Complete: everyone listens to everyone, leader pins R1;
    Star: the leader pins every follower, no follower edges."""
    A = np.zeros((M, M))
    B = np.zeros(M)
    k = kind.lower()
    if k == "chain":
        B[0] = 1
        for i in range(1, M):
            A[i, i - 1] = 1
    elif k == "ring":
        B[0] = 1
        for i in range(M):
            if M > 1:
                A[i, (i - 1) % M] = 1
    elif k == "complete":
        B[0] = 1
        A[:] = 1
        np.fill_diagonal(A, 0)
    elif k == "star":
        B[:] = 1
    else:
        raise PresetError([f"graph: unknown topology {kind!r}; choose one of {', '.join(TOPOLOGIES)}"])
    return A, B


def set_topology(p: Preset, kind: str) -> Preset:
    """A and B replaced by a named topology (see topology)."""
    A, B = topology(len(p.followers), kind)
    return edit(p, lambda d: _with_graph(d, A, B))


# ---------------------------------------------------------------- followers

def new_slot(offsets: np.ndarray) -> np.ndarray:
    """A sensible slot for a new follower: on the circle of the existing slots' largest radius
    (0.5 m if there is none), in the middle of the largest angular gap."""
    offsets = np.asarray(offsets, float).reshape(-1, 2)
    r = float(np.hypot(offsets[:, 0], offsets[:, 1]).max()) if len(offsets) else 0.0
    if r < 1e-6:
        r = 0.5
    if len(offsets) == 0:
        return np.array([0.0, r])
    ang = np.sort(np.arctan2(offsets[:, 1], offsets[:, 0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    k = int(np.argmax(gaps))
    a = ang[k] + gaps[k] / 2
    slot = np.array([r * math.cos(a), r * math.sin(a)])
    # Avoid landing on an existing slot (e.g. one slot only): push outwards.
    if len(offsets) and np.min(np.hypot(*(offsets - slot).T)) < 1e-3:
        slot *= 1.5
    return slot


def add_follower(p: Preset) -> Preset:
    """One more follower: a new slot (new_slot), a start pose near the leader at that slot,
    heading like the leader, an edge from the previous follower (or pinned if it is the first); every later
    pattern (formation event) keeps it at that slot."""
    M = len(p.followers)
    offs = np.array([f.offset for f in p.followers], float).reshape(-1, 2)
    slot = new_slot(offs)
    L = np.array(p.leader.pose, float)
    start = L[:2] + 1.6 * slot
    A = np.zeros((M + 1, M + 1))
    A[:M, :M] = adjacency(p)
    B = np.zeros(M + 1)
    B[:M] = p.graph.B
    if M == 0:
        B[0] = 1
    else:
        A[M, M - 1] = 1

    def fn(d):
        d["followers"].append({"pose": [float(start[0]), float(start[1]), float(L[2])],
                               "offset": [float(slot[0]), float(slot[1])]})
        _with_graph(d, A, B)
        for ev in d.get("events", []):           # a later pattern keeps the new follower at its slot
            if "formation" in ev:
                ev["formation"].append([float(slot[0]), float(slot[1])])
    return edit(p, fn)


def _events_without(d: dict, i: int) -> None:
    """The events of preset dict d once follower i (0-based) is removed: its slot out of every pattern, the
    events naming it gone, the followers after it renumbered (1-based in the preset)."""
    n = i + 1
    kept = []
    for ev in d.get("events", []):
        if "formation" in ev:
            del ev["formation"][i]
        elif "edge" in ev:
            if n in ev["edge"]:
                continue
            ev["edge"] = [k - (k > n) for k in ev["edge"]]
        else:
            key = "pin" if "pin" in ev else "fail"
            if ev[key] == n:
                continue
            ev[key] -= ev[key] > n
        kept.append(ev)
    if "events" in d:
        if kept:
            d["events"] = kept
        else:
            del d["events"]


def remove_follower(p: Preset, i: int) -> Preset:
    """Follower i (0-based) removed with its rows and columns of A, its entry of B and its events (the
    followers after it renumbered in the others)."""
    M = len(p.followers)
    if M <= 1:
        raise PresetError(["followers: a formation needs at least one follower"])
    if not 0 <= i < M:
        raise PresetError([f"followers: there is no R{i + 1}"])
    keep = [k for k in range(M) if k != i]
    A = adjacency(p)[np.ix_(keep, keep)]
    B = np.array(p.graph.B, float)[keep]

    def fn(d):
        del d["followers"][i]
        _with_graph(d, A, B)
        _events_without(d, i)
    return edit(p, fn)


# ---------------------------------------------------------------- pattern templates

TEMPLATES = ("Line", "V", "Wedge", "Circle", "Grid")


def template_offsets(kind: str, M: int, spacing: float) -> np.ndarray:
    """Slots (M, 2) m of a named shape around the leader (at the origin), neighbours spacing m apart:
    Line: a column behind (-y); V: two arms at 45 degrees; Wedge: rows of 2, 3, ... behind; Circle: a ring
    around the leader; Grid: rows of ceil(sqrt(M)) behind."""
    if not (math.isfinite(spacing) and spacing > 0):
        raise PresetError([f"spacing: {spacing:g} m; give a spacing > 0"])
    k = np.arange(M)
    kind_l = kind.lower()
    if kind_l == "line":
        return np.c_[np.zeros(M), -(k + 1) * spacing]
    if kind_l == "v":
        arm, side = k // 2 + 1, np.where(k % 2 == 0, -1.0, 1.0)
        return np.c_[side * arm * spacing * math.sqrt(0.5), -arm * spacing * math.sqrt(0.5)]
    if kind_l == "wedge":
        rows = [(r, j) for r in range(1, M + 1) for j in range(r + 1)][:M]
        return np.array([((j - r / 2) * spacing, -r * spacing) for r, j in rows], float)
    if kind_l == "circle":
        radius = max(spacing / (2 * math.sin(math.pi / M)), spacing) if M > 1 else spacing   # and the leader
        a = math.pi / 2 + 2 * math.pi * k / M
        return np.c_[radius * np.cos(a), radius * np.sin(a)]
    if kind_l == "grid":
        c = math.ceil(math.sqrt(M))
        return np.c_[(k % c - (c - 1) / 2) * spacing, -(k // c + 1) * spacing]
    raise PresetError([f"pattern: unknown shape {kind!r}; choose one of {', '.join(TEMPLATES)}"])


def set_pattern(p: Preset, kind: str, spacing: float) -> Preset:
    """Every follower's slot from a template (start poses and graph unchanged)."""
    offs = template_offsets(kind, len(p.followers), float(spacing))

    def fn(d):
        for f, o in zip(d["followers"], offs, strict=True):
            f["offset"] = [round(float(o[0]), 6), round(float(o[1]), 6)]
    return edit(p, fn)


# ---------------------------------------------------------------- presets on disk

def bundled_presets(folder: Path | None = None) -> list[tuple[str, Path]]:
    """(label, path) for every valid preset file in folder (default: the bundled presets); labels are the
    presets' names, made unique."""
    folder = presets_dir() if folder is None else folder
    out: list[tuple[str, Path]] = []
    seen: set[str] = set()
    if not folder.is_dir():
        return out
    for f in sorted(folder.glob("*.json")):
        try:
            if f.stat().st_size > GUI_MAX_UPLOAD_BYTES * 8:
                continue
            p = validate(f.read_bytes())
        except (OSError, PresetError, ValueError):
            continue
        label = p.name.strip() or f.stem
        if label in seen:
            label = f"{label} ({f.name})"
        seen.add(label)
        out.append((label, f))
    return out


def json_equal(a: Preset, b: Preset) -> bool:
    """Whether two presets save to the same JSON."""
    return json.loads(a.to_json()) == json.loads(b.to_json())
