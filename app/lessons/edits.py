"""Design edits applied to a preset: set a field by its path, add or remove an edge, pin a follower.

The edited design is validated like any preset (core.preset.parse_preset), so an edit that makes it
invalid is refused with the preset field named."""
from __future__ import annotations

import copy

from core.preset import Preset, PresetError
from core.preset_io import parse_preset

from .model import Edit


def _set(data: dict, path: str, value) -> None:
    """data[path] = value, path dotted with list indices ('followers.2.offset'); creates missing sections."""
    parts = path.split(".")
    node = data
    for n, key in enumerate(parts[:-1]):
        nxt = parts[n + 1]
        if isinstance(node, list):
            if not key.isdigit() or int(key) >= len(node):
                raise PresetError([f"{'.'.join(parts[:n + 1])}: no such entry (the list has {len(node)})"])
            node = node[int(key)]
        elif isinstance(node, dict):
            node = node.setdefault(key, [] if nxt.isdigit() else {})
        else:
            raise PresetError([f"{'.'.join(parts[:n + 1])}: is a value, not a section"])
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise PresetError([f"{path}: no such entry (the list has {len(node)})"])
        node[int(last)] = value
    elif isinstance(node, dict):
        if value is None:
            node.pop(last, None)            # null removes an optional field or section
        else:
            node[last] = value
    else:
        raise PresetError([f"{path}: its parent is a value, not a section"])


def _edge(data: dict, j: int, i: int, w: float) -> None:
    """Set a_ij (follower i receives from j, 1-based) to w (0 removes), in whichever graph form."""
    g = data["graph"]
    M = len(data["followers"])
    if not (1 <= i <= M and 1 <= j <= M) or i == j:
        raise PresetError([f"graph: no edge [{j}, {i}] between two different followers 1..{M}"])
    if g.get("A") is not None:
        g["A"][i - 1][j - 1] = w
        return
    edges = [e for e in g.get("edges", []) if not (int(e[0]) == j and int(e[1]) == i)]
    if w > 0:
        edges.append([j, i, w])
    g["edges"] = edges


def apply_edit(data: dict, e: Edit) -> None:
    """Apply one edit to a preset's JSON dict, in place (unvalidated: see apply_edits)."""
    if e.set is not None:
        _set(data, e.set, copy.deepcopy(e.value))
    elif e.add_edge is not None:
        _edge(data, e.add_edge[0], e.add_edge[1], 1.0 if e.weight is None else e.weight)
    elif e.remove_edge is not None:
        _edge(data, e.remove_edge[0], e.remove_edge[1], 0.0)
    elif e.pin is not None:
        B = data["graph"]["B"]
        if not 1 <= e.pin <= len(B):
            raise PresetError([f"graph.B: followers are numbered 1..{len(B)}, got {e.pin}"])
        B[e.pin - 1] = 1.0 if e.weight is None else e.weight


def apply_edits(preset: Preset, edits: list[Edit]) -> Preset:
    """The preset after the edits, validated; raises PresetError naming the preset field."""
    data = preset.model_dump(mode="json", exclude_none=True)
    for e in edits:
        apply_edit(data, e)
    return parse_preset(data)
