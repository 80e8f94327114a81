"""The journal of a sweep (runs.jsonl): one line of strict JSON per finished run, read back on resume."""
from __future__ import annotations

import json
import math

import numpy as np

NON_FINITE = "__float__"    # a journal's non-finite number: {"__float__": "nan" | "inf" | "-inf"} (valid JSON)


def _journal_value(x):
    if isinstance(x, float) and not math.isfinite(x):
        return {NON_FINITE: repr(float(x))}
    return x


def _journal_object(d: dict):
    if len(d) == 1 and NON_FINITE in d and d[NON_FINITE] in ("nan", "inf", "-inf"):
        return float(d[NON_FINITE])
    return d


def read_journal(path) -> dict[str, dict]:
    """{run_id: row of run_variant} of the runs recorded in a journal file (unreadable lines skipped); the
    non-finite numbers come back as the floats they were."""
    out: dict[str, dict] = {}
    try:
        with open(path, encoding="utf-8") as f:
            for line in f:
                try:
                    rec = json.loads(line, object_hook=_journal_object)
                    out[str(rec["run_id"])] = dict(rec["row"])
                except (ValueError, KeyError, TypeError):
                    continue       # a line cut short by an interruption
    except FileNotFoundError:
        pass
    return out


def _append(f, rid: str, row: dict) -> None:
    """One line of strict JSON (no NaN or Infinity tokens, which JSON readers refuse): the row, its non-finite
    numbers tagged (NON_FINITE) so that read_journal gives them back."""
    row = {k: _journal_value(v.item() if isinstance(v, np.floating) else v) for k, v in row.items()}
    f.write(json.dumps({"run_id": rid, "row": row}, default=str, allow_nan=False) + "\n")
    f.flush()
