"""What the preset schema says about one field: its kind, choices, bounds, default and description.

Views build their editors from this, so a field's hint, bounds and choices are written once, in
``core.preset``.
"""
from __future__ import annotations

import types
import typing
from dataclasses import dataclass

from pydantic import BaseModel

from .preset import Preset


@dataclass(frozen=True)
class FieldSpec:
    """One preset field. kind: 'int', 'float', 'bool', 'str' or 'choice'; lo / hi the bounds (None:
    unbounded), lo_open / hi_open whether they are excluded; optional: the field may be left out."""
    path: str
    kind: str
    choices: tuple[str, ...]
    lo: float | None
    hi: float | None
    lo_open: bool
    hi_open: bool
    optional: bool
    default: object
    description: str

    def bounds_text(self) -> str:
        """e.g. '0 < T <= 10' for the hint of an editor ('' without bounds)."""
        name = self.path.split(".")[-1]
        lo = "" if self.lo is None else f"{self.lo:g} {'<' if self.lo_open else '<='} "
        hi = "" if self.hi is None else f" {'<' if self.hi_open else '<='} {self.hi:g}"
        return f"{lo}{name}{hi}" if lo or hi else ""


def _unwrap(ann) -> tuple[object, bool, list]:
    """(inner type, optional, metadata found in Annotated) of an annotation."""
    optional, meta = False, []
    while True:
        origin = typing.get_origin(ann)
        if origin is typing.Annotated:
            meta += list(ann.__metadata__)
            ann = ann.__origin__
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(ann) if a is not type(None)]
            optional = optional or len(args) < len(typing.get_args(ann))
            ann = args[0] if len(args) == 1 else ann
            if len(args) != 1:
                return ann, optional, meta
        else:
            return ann, optional, meta


def field_spec(path: str) -> FieldSpec:
    """The schema's word on a dotted preset path such as 'mpc.R' or 'duration'; KeyError if unknown."""
    model: type[BaseModel] = Preset
    keys = path.split(".")
    for k in keys[:-1]:
        inner, _, _ = _unwrap(model.model_fields[k].annotation)
        if not (isinstance(inner, type) and issubclass(inner, BaseModel)):
            raise KeyError(path)
        model = inner
    f = model.model_fields[keys[-1]]
    inner, optional, meta = _unwrap(f.annotation)
    meta = list(f.metadata) + meta
    choices: tuple[str, ...] = ()
    if typing.get_origin(inner) is typing.Literal:
        kind, choices = "choice", tuple(str(c) for c in typing.get_args(inner))
    elif inner is bool:
        kind = "bool"
    elif inner is int:
        kind = "int"
    elif inner is float:
        kind = "float"
    elif inner is str:
        kind = "str"
    else:
        raise KeyError(f"{path}: not a single value")
    lo = hi = None
    lo_open = hi_open = False
    bounds = (("gt", True, True), ("ge", True, False), ("lt", False, True), ("le", False, False))
    for m in meta:
        for attr, is_lo, is_open in bounds:
            v = getattr(m, attr, None)
            if v is not None:
                if is_lo:
                    lo, lo_open = float(v), is_open
                else:
                    hi, hi_open = float(v), is_open
    default = None if f.is_required() else f.get_default(call_default_factory=True)
    return FieldSpec(path=path, kind=kind, choices=choices, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open,
                     optional=optional or default is None and not f.is_required(), default=default,
                     description=f.description or "")
