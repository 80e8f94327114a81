"""One run of a sweep -> one flat row: the summary's scalars under dotted paths, the run's wall time and
worker; the row's columns, known before anything runs."""
from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np

from .plan import Plan, Variant

LOCAL = "local"             # the worker column of runs in this process


def flatten(obj, prefix: str = "") -> dict[str, Any]:
    """Every scalar of a nested summary as {dotted.path: value}; list entries by index; NaN/inf -> None."""
    out: dict[str, Any] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}{i}."))
    else:
        key = prefix[:-1]
        if isinstance(obj, (np.bool_, bool)):
            out[key] = bool(obj)
        elif isinstance(obj, (np.integer, int)):
            out[key] = int(obj)
        elif isinstance(obj, (np.floating, float)):
            out[key] = float(obj) if math.isfinite(obj) else None
        else:
            out[key] = obj
    return out


def _worker_name() -> str:
    try:
        from distributed import get_worker
        return str(get_worker().address)
    except (ImportError, ValueError):
        return LOCAL


def simulate_preset(preset_json: str, backend: str = "auto"):
    """(summary dict, Result) of one preset: analyze, simulate and summarize, as ``formation-designer run``."""
    from core.analysis import analyze
    from core.controller import Controller
    from core.metrics import summarize
    from core.scenario import scenario_from_dict
    from core.simulate import Simulation
    sc = scenario_from_dict(preset_json)
    an = analyze(sc)
    sim = Simulation(sc)
    if backend != "auto":
        sim.controller = Controller(sc, backend=backend)
    result = sim.run()
    return summarize(result, an), result


def run_variant(preset_json: str, keep: bool = False) -> dict:
    """Run one variant; {"row": the summary's flat scalars + error, run_wall_s, worker, "summary": the
    summary dict (None on error), "result": the Result when keep, else None}. Never raises for a failing run."""
    t0 = time.perf_counter()
    try:
        summary, result = simulate_preset(preset_json)
        row = {"error": None, **flatten(summary)}
    except Exception as e:  # noqa: BLE001 - a failing run is a row with its error
        summary, result = None, None
        row = {"error": f"{type(e).__name__}: {e}"}
    row["run_wall_s"] = time.perf_counter() - t0
    row["worker"] = _worker_name()
    return {"row": row, "summary": summary, "result": result if keep else None}


def _row_columns(plan: Plan) -> list[str]:
    """The columns of a row, from a one-step run (numpy reference) of the first variant."""
    head = ["run_id", *(_vary_column(p) for p in plan.paths), "sample", "sample_seed", "error"]
    if not plan.variants:
        return head
    data = json.loads(plan.variants[0].preset_json)
    data["duration"] = data["mpc"]["T"]
    try:
        summary, _ = simulate_preset(json.dumps(data), backend="numpy")
    except Exception:  # noqa: BLE001 - a run that fails is reported by its row; the columns are then unknown
        return head
    return [*head, *flatten(summary), "run_wall_s", "worker"]


def _vary_column(path: str) -> str:
    # A path equal to a summary field's name ('followers', 'name') keeps its column apart.
    return f"{path} (varied)" if path in ("name", "followers", "steps", "scheme", "converged", "diverged") else path


def full_row(v: Variant, run_row: dict) -> dict:
    """The row of the results for variant v from run_variant's row: varied values, sample, seed, id first."""
    vals = {_vary_column(p): (x if not isinstance(x, (list, dict)) else json.dumps(x)) for p, x in v.values.items()}
    return {"run_id": v.run_id, **vals, "sample": v.sample, "sample_seed": v.sample_seed, **run_row}
