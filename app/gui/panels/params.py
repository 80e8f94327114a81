"""The Parameters tab: one editor per preset field, made from one table.

The table gives only what is about presentation (label, folder, step, text box or number box); kind,
choices, bounds and the description come from the preset schema (``core.fields``), and whether a change
resets the run from ``core.simulate.RESET_FIELDS``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import viser

from core import Preset
from core.fields import FieldSpec, field_spec
from core.simulate import RESET_FIELDS

from .. import intents as it
from ..design_edits import get_field
from ..text import fmt_number
from .wiring import Wiring

FOLDERS = {"duration": "Run", "mpc": "MPC", "limits": "Limits", "leader": "Leader", "coordination": "Coordination",
           "solver": "Solver"}
OPEN_FOLDERS = ("Run", "MPC", "Leader")


@dataclass(frozen=True)
class Param:
    """One editor: label, preset path, step of a number box (None: a text box, for values over many
    decades such as weights and tolerances; choices and booleans ignore it)."""
    label: str
    path: str
    step: float | None = None


PARAMS: tuple[Param, ...] = (
    Param("Duration (s)", "duration", 1.0),
    Param("T: sampling period (s)", "mpc.T", 0.01),
    Param("N: prediction horizon", "mpc.N", 1),
    Param("N_u: control horizon", "mpc.Nu", 1),
    Param("Q: error weight", "mpc.Q"),
    Param("R: increment weight", "mpc.R"),
    Param("alpha", "mpc.alpha", 0.1),
    Param("Transform frame", "mpc.frame"),
    Param("v_max (m/s)", "limits.v_max", 0.1),
    Param("v_min (m/s)", "limits.v_min"),
    Param("omega_max (rad/s)", "limits.omega_max", 0.1),
    Param("dv_max (per step)", "limits.dv_max", 0.1),
    Param("domega_max (per step)", "limits.domega_max", 0.1),
    Param("e_max", "limits.e_max", 0.5),
    Param("Leader v (m/s)", "leader.v", 0.05),
    Param("Leader omega (rad/s)", "leader.omega", 0.05),
    Param("Scheme", "coordination.scheme"),
    Param("Max rounds", "coordination.max_rounds", 10),
    Param("Exchange tol", "coordination.tol"),
    Param("Solver", "solver.method"),
    Param("Solver tol", "solver.tol"),
    Param("Max solver iterations", "solver.max_iter", 1000),
    Param("Warm start", "solver.warm_start"),
)
LABELS = {p.path: p.label for p in PARAMS} | {"name": "Name", "description": "Description"}


def short_label(path: str) -> str:
    """The editor's name without its explanation ('N_u: control horizon' -> 'N_u'), for messages."""
    return LABELS.get(path, path).split(":")[0].split(" (")[0]


def hint(spec: FieldSpec) -> str:
    """The editor's hint: the schema's description, its bounds, and whether a change resets the run."""
    parts = [spec.description[:1].upper() + spec.description[1:]] if spec.description else []
    if spec.bounds_text():
        parts.append(spec.bounds_text())
    if spec.optional and spec.kind != "choice":
        parts.append("empty: the default")
    if spec.path in RESET_FIELDS:
        parts.append("changing it resets the run")
    return "; ".join(parts)


def parse(spec: FieldSpec, value: Any) -> Any:
    """The widget's value as the preset's value; ValueError names what is wrong (None: leave it out)."""
    if spec.kind in ("int", "float"):
        s = str(value).strip()
        if s == "" and spec.optional:
            return None
        try:
            x = float(s)
        except ValueError:
            raise ValueError(f"'{value}' is not a valid number") from None
        if not math.isfinite(x):
            raise ValueError(f"'{value}' is not a finite number")
        if spec.kind == "int":
            if not x.is_integer():
                raise ValueError(f"'{value}' is not a whole number")
            return int(x)
        return x
    if spec.kind == "bool":
        return bool(value)
    return str(value)


class ParamsPanel:
    """Handles: widgets[path], the editor of each preset path in PARAMS."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring, p: Preset):
        self.widgets: dict[str, Any] = {}
        self.specs = {q.path: field_spec(q.path) for q in PARAMS}
        self._text = {q.path for q in PARAMS if q.step is None and self.specs[q.path].kind in ("int", "float")}
        reset_labels = ", ".join(short_label(f) for f in RESET_FIELDS)
        gui.add_markdown(f"Weights, limits, leader twist, scheme and solver apply **live**; {reset_labels} reset the "
                         "run. Invalid values are refused.")
        folders: dict[str, viser.GuiFolderHandle] = {}
        for q in PARAMS:
            spec = self.specs[q.path]
            name = FOLDERS[q.path.split(".")[0]]
            if name not in folders:
                folders[name] = gui.add_folder(name, expand_by_default=name in OPEN_FOLDERS)
            with folders[name]:
                w = self._add(gui, q, spec, get_field(p, q.path))
            typed = spec.kind in ("int", "float")      # applied once typing pauses
            wiring.on_update(w, lambda ev, path=q.path, typed=typed: it.SetParam(path, ev.target.value, typed))
            self.widgets[q.path] = w

    def _add(self, gui: viser.GuiApi, q: Param, spec: FieldSpec, val: Any) -> Any:
        h = hint(spec)
        if spec.kind == "choice":
            return gui.add_dropdown(q.label, spec.choices, initial_value=spec.choices[0] if val is None else str(val),
                                    hint=h)
        if spec.kind == "bool":
            return gui.add_checkbox(q.label, bool(val), hint=h)
        if q.path in self._text:
            return gui.add_text(q.label, fmt_number(val), hint=h)
        if spec.kind == "int":
            return gui.add_number(q.label, int(val), step=int(q.step or 1), hint=h)
        return gui.add_number(q.label, float(val), step=float(q.step or 0.1), hint=h)

    def shown(self, path: str, val: Any) -> Any:
        """What the editor of path shows for the preset value val."""
        spec = self.specs[path]
        if spec.kind == "choice":
            return spec.choices[0] if val is None else str(val)
        if spec.kind == "bool":
            return bool(val)
        if path in self._text:
            return fmt_number(val)
        return int(val) if spec.kind == "int" else float(val)

    def show(self, p: Preset, pending: set[str]) -> None:
        """Every editor from the design, except those with typed text still waiting to be applied."""
        for path, w in self.widgets.items():
            if path in pending:
                continue
            val = get_field(p, path)
            if path in self._text and val is not None:
                try:
                    if float(w.value) == float(val):     # '1e4' stays as typed
                        continue
                except ValueError:
                    pass
            nv = self.shown(path, val)
            if w.value != nv:
                w.value = nv
