"""The Parameters tab: one editor per entry of the parameter table (``app.gui.parameters``)."""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

from core import Preset
from core.fields import FieldSpec, field_spec
from core.simulate import RESET_FIELDS

from .. import intents as it
from ..design_edits import get_field
from ..parameters import FOLDERS, OPEN_FOLDERS, PARAMS, Param, hint, short_label
from ..text import fmt_number
from .wiring import Wiring


def _setter(path: str, typed: bool) -> Callable[[Any], it.Intent]:
    return lambda ev: it.SetParam(path, ev.target.value, typed)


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
            wiring.on_update(w, _setter(q.path, typed=spec.kind in ("int", "float")))   # numbers: once typing pauses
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
            if path in self._text and isinstance(val, (int, float)):
                try:
                    if float(w.value) == float(val):     # '1e4' stays as typed
                        continue
                except ValueError:
                    pass
            nv = self.shown(path, val)
            if w.value != nv:
                w.value = nv
