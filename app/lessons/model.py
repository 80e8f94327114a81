"""The lesson file format (JSON, pydantic v2 like the presets): a title, a goal, a start preset and ordered
steps, each with a declarative check (named quantities compared with values, combined with all/any) and
its reference solution (design edits). A lesson never carries code. docs/LESSONS.md describes it."""
from __future__ import annotations

import json
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    field_validator,
    model_validator,
)

from .quantities import OPS, QUANTITIES, value_problem

LESSON_VERSION = 1
MAX_LESSON_BYTES = 2_000_000
MAX_STEPS = 30
MAX_DEPTH = 4           # all/any nested at most this deep
Scalar = StrictBool | StrictInt | StrictFloat | StrictStr
Value = Scalar | list[Scalar]


class LessonError(ValueError):
    """A lesson that cannot be used; ``errors`` lists 'field.path: problem' lines."""

    def __init__(self, errors: list[str]):
        self.errors = list(errors)
        super().__init__("; ".join(self.errors))


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Check(_Model):
    """Either one comparison (quantity, op, value) or all/any of further checks."""
    quantity: str | None = Field(None, description="a name from app.lessons.quantities.QUANTITIES")
    op: str | None = Field(None, description="==, !=, <, <=, >, >=, in, contains")
    value: Value | None = Field(None, description="what the quantity is compared with")
    all: list[Check] | None = Field(None, min_length=1, max_length=20, description="every one holds")
    any: list[Check] | None = Field(None, min_length=1, max_length=20, description="one at least holds")

    @field_validator("quantity")
    @classmethod
    def _known(cls, q: str) -> str:
        if q not in QUANTITIES:
            raise ValueError(f"unknown quantity {q!r} (known: {', '.join(QUANTITIES)})")
        return q

    @field_validator("op")
    @classmethod
    def _op(cls, op: str) -> str:
        if op not in OPS:
            raise ValueError(f"unknown comparison {op!r} (known: {', '.join(OPS)})")
        return op

    @model_validator(mode="after")
    def _one_form(self):
        forms = [k for k in ("quantity", "all", "any") if getattr(self, k) is not None]
        if len(forms) != 1:
            raise ValueError("give exactly one of 'quantity' (with 'op' and 'value'), 'all' and 'any'")
        if self.quantity is None:
            if self.op is not None or self.value is not None:
                raise ValueError("'op' and 'value' belong to a comparison with a 'quantity', not to all/any")
            if self.depth() > MAX_DEPTH:
                raise ValueError(f"all/any nested more than {MAX_DEPTH} deep")
            return self
        if self.op is None or self.value is None:
            raise ValueError(f"the comparison of {self.quantity!r} needs 'op' and 'value'")
        kind = QUANTITIES[self.quantity].kind
        if kind not in OPS[self.op]:
            raise ValueError(f"op: {self.op!r} does not apply to {self.quantity!r} (a {kind})")
        why = value_problem(kind, self.op, self.value)
        if why:
            raise ValueError(f"value: {why} for {self.quantity!r}")
        return self

    def depth(self) -> int:
        """How deep all/any nest below this check (a comparison: 0)."""
        subs = self.all or self.any or []
        return 1 + max(c.depth() for c in subs) if subs else 0

    def quantities(self) -> set[str]:
        """Every quantity this check reads."""
        if self.quantity is not None:
            return {self.quantity}
        return set().union(*(c.quantities() for c in (self.all or self.any or [])))

    def text(self) -> str:
        """The check as a person reads it: 'rho < 1 and R <= 147'."""
        if self.quantity is not None:
            return f"{self.quantity} {self.op} {json.dumps(self.value)}"
        word = " and " if self.all else " or "
        return "(" + word.join(c.text() for c in (self.all or self.any or [])) + ")"


class Edit(_Model):
    """One design edit, exactly one of: set (a preset field by its path, e.g. 'mpc.R' or
    'followers.2.offset', to value), add_edge [j, i] (follower i receives from j, 1-based; weight, default
    1), remove_edge [j, i], pin i (b_i = weight, default 1; 0 unpins)."""
    set: Annotated[str, Field(min_length=1, max_length=200)] | None = None
    value: Any | None = None
    add_edge: tuple[StrictInt, StrictInt] | None = None
    remove_edge: tuple[StrictInt, StrictInt] | None = None
    pin: StrictInt | None = None
    weight: Annotated[float, Field(ge=0, le=1000000.0)] | None = None

    @model_validator(mode="after")
    def _one_kind(self):
        kinds = [k for k in ("set", "add_edge", "remove_edge", "pin") if getattr(self, k) is not None]
        if len(kinds) != 1:
            raise ValueError("give exactly one of 'set', 'add_edge', 'remove_edge' and 'pin'")
        if (self.set is None) != ("value" not in self.model_fields_set):
            raise ValueError("'value' goes with 'set' (and 'set' needs one)")
        if self.weight is not None and kinds[0] not in ("add_edge", "pin"):
            raise ValueError(f"weight: a '{kinds[0]}' edit takes no weight")
        if self.add_edge is not None and self.weight == 0:
            raise ValueError("weight: an added edge needs a weight > 0 (use remove_edge to remove one)")
        return self


class Step(_Model):
    """One step: what to do, where, the check, hints, what to notice, and the edits that pass it."""
    instruction: str = Field(min_length=1, max_length=5000, description="markdown; may cite the paper")
    concerns: str = Field(min_length=1, max_length=200, description="the tab or control it concerns")
    check: Check
    hints: list[Annotated[str, Field(min_length=1, max_length=2000)]] = Field(min_length=1, max_length=2)
    notice: str = Field(min_length=1, max_length=5000, description="what to notice once it passes")
    solution: list[Edit] = Field(min_length=1, max_length=50, description="the reference design edits")


class Lesson(_Model):
    """A whole lesson (JSON, schema_version 1); start: a bundled preset's file name, or a preset inline."""
    schema_version: StrictInt
    title: str = Field(min_length=1, max_length=200)
    goal: str = Field(min_length=1, max_length=5000)
    start: StrictStr | dict[str, Any]
    steps: list[Step] = Field(min_length=1, max_length=MAX_STEPS)

    @field_validator("schema_version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != LESSON_VERSION:
            raise ValueError(f"unsupported schema_version {v}; this program reads version {LESSON_VERSION}")
        return v
