"""The parameter table: which preset fields the Parameters tab edits and how widget values become
preset values (no viser).

The table gives only what is about presentation (label, step, text box or number box); kind, choices,
bounds and the description come from the preset schema (``core.fields``), and whether a change resets the
run from ``core.simulate.RESET_FIELDS``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from core.fields import FieldSpec
from core.simulate import RESET_FIELDS

FOLDERS = {"duration": "Run", "mpc": "MPC", "limits": "Limits", "leader": "Leader", "coordination": "Coordination",
           "solver": "Solver", "safety": "Bodies", "network": "Network"}
# open from the start: the paper's lesson is the scheme, contacts avoided or not and the network's losses
# (issue 23 item 18: they hid in closed folders)
OPEN_FOLDERS = ("Run", "MPC", "Leader", "Coordination", "Bodies", "Network")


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
    Param("Body radius (m)", "safety.radius"),
    Param("Avoid contacts", "safety.avoid"),
    Param("Barrier rate gamma", "safety.gamma"),
    Param("Loss: fraction of messages lost", "network.loss"),
    Param("Burst: mean run of losses (periods)", "network.burst"),
    Param("Delay (periods)", "network.delay"),
    Param("Range (m)", "network.range"),
    Param("Seed of the losses", "network.seed"),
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
