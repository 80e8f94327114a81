"""Sweeps and Monte Carlo: many runs of variants of one preset, here or on a Dask cluster.

A sweep spec (a dict, or the JSON of ``formation-designer sweep SPEC.json``)::

    {"base": "presets/paper-section-vi.json",        # a preset file (or a preset dict)
     "vary": {"mpc.R": [10, 100, 1000],               # dotted paths into the preset: lists of values,
              "coordination.scheme": ["hold", "exchange"],
              "mpc.Q": {"linspace": [1e3, 1e4, 4]}},  # {"linspace": [a, b, n]}, {"logspace": [a, b, n]}
     "samples": 1, "perturb": {"start_xy": 0.0, "start_theta": 0.0}, "seed": 0,
     "plot": {"x": "mpc.R", "y": "settling_time", "color": "coordination.scheme", "logx": true}}

The runs are the full grid of ``vary`` (in the spec's order, the last path varying fastest) times
``samples``. Paths are those of the preset schema, list entries by their 0-based index as in the
preset's error messages (``followers.2.offset``, ``graph.A.0.2``). ``logspace`` is numpy's: 10**a to
10**b. With perturbation, sample s of every grid point starts from the same random draw (common random
numbers, so grid points are compared on equal starts): its seed is ``sample_seed(seed, s)`` and each
follower's start x, y move by uniform(-start_xy, start_xy) m and theta by uniform(-start_theta,
start_theta) rad, drawn as ``perturb_poses`` says. Every variant is a complete preset, validated before
anything runs, and identified by ``run_id``, a hash of its canonical JSON: a direct ``run`` of that
preset gives the same summary (``run_variant`` is the command line's path: analyze, simulate,
summarize).

One run gives one flat row (``flatten``): the varied values (columns named by their paths), ``sample``
and ``sample_seed``, ``run_id``, ``error`` (None, or why the run failed: a failing run is a row, never
the end of the sweep), every scalar of summary.json under its dotted path (lists by index:
``solver.rounds_per_step.0`` is the heading subsystem's), ``run_wall_s`` (the whole run on its worker, s)
and ``worker`` (the Dask worker's address, or ``local`` for a run in this process).

``sweep(spec)`` runs them on a Dask cluster (``distributed``): a local one of ``workers`` processes
(default: one per core) started and stopped here, or an existing one at ``scheduler``; ``workers=0``
runs them one after the other in this process. Each worker imports the engine and loads the compiled
kernels once, when it starts (``EngineWarmup``), not once per run. With a ``journal`` file, finished
rows are appended as they arrive and a sweep started again with the same journal only runs what is
missing.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from distributed.diagnostics.plugin import WorkerPlugin
from pydantic import BaseModel

from .preset import MAX_ERRORS, Preset, PresetError
from .preset_io import parse_preset, read_preset

SPEC_KEYS = ("base", "vary", "samples", "perturb", "seed", "plot")
PERTURB_KEYS = ("start_xy", "start_theta")
PLOT_KEYS = ("x", "y", "color", "logx", "logy")
MAX_RUNS = 100_000          # runs in one sweep at most (the grid is expanded and validated up front)
LOCAL = "local"             # the worker column of runs in this process


class SweepError(ValueError):
    """A sweep spec that cannot be run; ``errors`` lists 'where: problem' lines (as PresetError)."""

    def __init__(self, errors: list[str]):
        self.errors = list(errors)
        super().__init__("; ".join(self.errors))


@dataclass(frozen=True)
class Variant:
    """One run of a sweep: the values set at the vary paths, the sample, and the full preset."""
    values: dict[str, Any]
    sample: int
    sample_seed: int
    preset_json: str            # canonical JSON (Preset.to_json) of the validated variant
    run_id: str                 # hash of preset_json


@dataclass
class Plan:
    """A parsed, validated spec: its variants in grid order (samples innermost) and the plot request."""
    spec: dict
    base: Preset
    paths: list[str]
    variants: list[Variant]
    plot: dict | None
    samples: int
    columns: list[str] = field(default_factory=list)    # of a row, known before anything runs (from a
    # one-step run of the first variant; only the leading ones, up to 'error', if that run fails)


# ---------------------------------------------------------------- spec parsing and validation

def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _values(path: str, v) -> list:
    """The values of one vary entry: a list, or {"linspace": [a, b, n]} / {"logspace": [a, b, n]}."""
    where = f"vary.{path}"
    if isinstance(v, list):
        if not v:
            raise SweepError([f"{where}: the list of values is empty"])
        return v
    if isinstance(v, dict) and len(v) == 1 and next(iter(v)) in ("linspace", "logspace"):
        kind, args = next(iter(v.items()))
        if not (isinstance(args, list) and len(args) == 3 and all(_number(a) for a in args)):
            raise SweepError([f"{where}.{kind}: expected [a, b, n] (three numbers), got {json.dumps(args)}"])
        a, b, n = args
        if n != int(n) or not 1 <= n <= MAX_RUNS:
            raise SweepError([f"{where}.{kind}: n = {n} must be a whole number from 1 to {MAX_RUNS}"])
        fn = np.linspace if kind == "linspace" else np.logspace
        with np.errstate(over="ignore"):
            out = [float(x) for x in fn(a, b, int(n))]
        if not all(math.isfinite(x) for x in out):
            raise SweepError([f"{where}.{kind}: 10**{max(a, b):g} is too large for a number"])
        return out
    raise SweepError([f"{where}: expected a list of values, {{\"linspace\": [a, b, n]}} or "
                      f"{{\"logspace\": [a, b, n]}}, got {json.dumps(v)[:80]}"])


def _check_path(base: Preset, path: str) -> None:
    """Raise SweepError unless path names a field (or list entry) of the preset schema."""
    obj: Any = base
    done: list[str] = []
    parts = path.split(".") if path else [""]
    for part in parts:
        here = ".".join(done) or "the preset"
        if isinstance(obj, BaseModel):
            fields = type(obj).model_fields
            if part not in fields:
                raise SweepError([f"vary.{path}: '{part}' is not a field of {here} "
                                  f"(it has: {', '.join(fields)})"])
            obj = getattr(obj, part)
        elif isinstance(obj, (list, tuple)):
            if not (part.isdigit() and int(part) < len(obj)):
                raise SweepError([f"vary.{path}: '{part}' is not an entry of {here}, which has "
                                  f"{len(obj)} (0-based: 0..{len(obj) - 1})"])
            obj = obj[int(part)]
        elif obj is None:
            raise SweepError([f"vary.{path}: {here} is not set in the base preset, so it has no '{part}'; "
                              f"vary {here} itself"])
        else:
            raise SweepError([f"vary.{path}: {here} is a single value, it has no '{part}'"])
        done.append(part)


def _set(data: dict, path: str, value) -> None:
    """Set data[path] for a dotted path already checked by _check_path (lists indexed by number)."""
    *head, last = path.split(".")
    obj: Any = data
    for part in head:
        obj = obj[int(part)] if isinstance(obj, list) else obj[part]
    if isinstance(obj, list):
        obj[int(last)] = value
    else:
        obj[last] = value


def sample_seed(seed: int, sample: int) -> int:
    """The seed of sample ``sample`` of a sweep with ``seed``: numpy SeedSequence([seed, sample])'s first word."""
    return int(np.random.SeedSequence([seed, sample]).generate_state(1)[0])


def perturb_poses(poses: np.ndarray, seed: int, start_xy: float, start_theta: float) -> np.ndarray:
    """poses (M, 3) [m, m, rad] moved by uniform(-start_xy, start_xy) in x, y and uniform(-start_theta,
    start_theta) in theta, drawn from numpy.random.default_rng(seed): first the (M, 2) xy, then the (M,) theta."""
    rng = np.random.default_rng(seed)
    dxy = rng.uniform(-start_xy, start_xy, (len(poses), 2))
    dth = rng.uniform(-start_theta, start_theta, len(poses))
    out = np.array(poses, dtype=float)
    out[:, :2] += dxy
    out[:, 2] += dth
    return out


def run_id(preset_json: str) -> str:
    """The key of a run: the first 16 hex digits of the SHA-256 of its preset's canonical JSON."""
    return hashlib.sha256(preset_json.encode("utf-8")).hexdigest()[:16]


def _value_text(values: dict) -> str:
    return ", ".join(f"{p} = {json.dumps(v)}" for p, v in values.items())


def load_base(base, search=()) -> Preset:
    """The spec's base: a preset dict, or a preset file (a relative name is looked for in each folder of
    ``search`` in turn, then taken from the current folder). Raises SweepError naming 'base'."""
    if isinstance(base, dict):
        try:
            return parse_preset(base)
        except PresetError as e:
            raise SweepError([f"base.{ln}" for ln in e.errors]) from None
    if not isinstance(base, str) or not base:
        raise SweepError([f"base: expected a preset file name or a preset object, got {json.dumps(base)[:80]}"])
    p = Path(base)
    if not p.is_absolute():
        p = next((Path(d) / p for d in search if (Path(d) / p).is_file()), p)
    try:
        return read_preset(p)
    except PresetError as e:
        raise SweepError([f"base ({base}): {ln}" for ln in e.errors]) from None


def parse_spec(spec, search=()) -> Plan:
    """Validate a sweep spec (dict or JSON text) and expand it into its variants, each validated.

    ``search``: folders where a relative base file name is looked for first (load_base).

    Raises SweepError listing every problem found: the spec's key, or the variant's values and the
    preset field with its problem. Nothing is run.
    """
    if isinstance(spec, (str, bytes)):
        try:
            spec = json.loads(spec)
        except json.JSONDecodeError as e:
            raise SweepError([f"spec: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}"]) from None
    if not isinstance(spec, dict):
        raise SweepError([f"spec: the top level must be a JSON object, got {type(spec).__name__}"])
    errs = [f"{k}: unknown key (a sweep spec has {', '.join(SPEC_KEYS)})" for k in spec if k not in SPEC_KEYS]
    if "base" not in spec:
        errs.append("base: missing (the preset file the variants start from)")
    vary = spec.get("vary", {})
    if not isinstance(vary, dict):
        errs.append(f"vary: expected an object of dotted paths and their values, got {json.dumps(vary)[:80]}")
        vary = {}
    samples = spec.get("samples", 1)
    if not (isinstance(samples, int) and not isinstance(samples, bool) and 1 <= samples <= MAX_RUNS):
        errs.append(f"samples: {json.dumps(samples)} must be a whole number from 1 to {MAX_RUNS}")
        samples = 1
    seed = spec.get("seed", 0)
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        errs.append(f"seed: {json.dumps(seed)} must be a whole number >= 0")
        seed = 0
    perturb = spec.get("perturb", {})
    amp = {"start_xy": 0.0, "start_theta": 0.0}
    if not isinstance(perturb, dict):
        errs.append(f"perturb: expected an object with {', '.join(PERTURB_KEYS)}, got {json.dumps(perturb)[:80]}")
    else:
        for k, v in perturb.items():
            if k not in PERTURB_KEYS:
                errs.append(f"perturb.{k}: unknown key (perturb has {', '.join(PERTURB_KEYS)})")
            elif not (_number(v) and v >= 0):
                errs.append(f"perturb.{k}: {json.dumps(v)} must be a number >= 0 (m for start_xy, rad for "
                            "start_theta)")
            else:
                amp[k] = float(v)
    perturbed = amp["start_xy"] > 0 or amp["start_theta"] > 0
    if samples > 1 and not perturbed:
        errs.append(f"samples: {samples} samples without perturb.start_xy or perturb.start_theta would be "
                    f"{samples} identical runs; set a perturbation")
    if errs:
        raise SweepError(errs)

    base = load_base(spec["base"], search)
    values: dict[str, list] = {}
    for path, v in vary.items():
        _check_path(base, path)
        values[path] = _values(path, v)
    n_grid = math.prod(len(v) for v in values.values())
    if n_grid * samples > MAX_RUNS:
        raise SweepError([f"vary: {n_grid} grid points x {samples} samples = {n_grid * samples} runs is more than "
                          f"the limit of {MAX_RUNS}"])
    plot = _parse_plot(spec.get("plot"), list(values))

    data0 = base.model_dump(mode="json")
    seeds = [sample_seed(seed, s) for s in range(samples)]
    variants: list[Variant] = []
    errs = []
    for combo in itertools.product(*values.values()):
        chosen = dict(zip(values, combo, strict=True))
        data = json.loads(json.dumps(data0))
        for p, v in chosen.items():
            _set(data, p, v)
        for s in range(samples):
            d = data
            if perturbed:
                d = json.loads(json.dumps(data))
                poses = np.array([f["pose"] for f in d["followers"]], dtype=float) \
                    if isinstance(d.get("followers"), list) and all(isinstance(f, dict) and "pose" in f
                                                                    for f in d["followers"]) else None
                if poses is not None and poses.ndim == 2 and poses.shape[1] == 3:
                    new = perturb_poses(poses, seeds[s], amp["start_xy"], amp["start_theta"])
                    for f, pose in zip(d["followers"], new.tolist(), strict=True):
                        f["pose"] = pose
            try:
                preset = parse_preset(d)
            except PresetError as e:
                head = _value_text(chosen) + (f", sample {s}" if perturbed else "")
                errs += [f"variant {head}: {ln}" for ln in e.errors]
                if len(errs) >= MAX_ERRORS:
                    break
                continue
            text = preset.to_json()
            variants.append(Variant(values=chosen, sample=s, sample_seed=seeds[s], preset_json=text,
                                    run_id=run_id(text)))
        if len(errs) >= MAX_ERRORS:
            errs = errs[:MAX_ERRORS] + ["... and possibly more (only the first problems are listed)"]
            break
    if errs:
        raise SweepError(errs)
    norm = {"base": spec["base"], "vary": vary, "samples": samples, "perturb": amp, "seed": seed}
    if plot is not None:
        norm["plot"] = plot
    plan = Plan(spec=norm, base=base, paths=list(values), variants=variants, plot=plot, samples=samples)
    plan.columns = _row_columns(plan)
    if plot is not None and "error" not in plan.columns[-1:]:      # known columns: check y now
        plot["y"] = resolve_column(plot["y"], plan.columns, "plot.y")
    return plan


def _parse_plot(plot, paths: list[str]) -> dict | None:
    if plot is None:
        return None
    if not isinstance(plot, dict):
        raise SweepError([f"plot: expected an object with {', '.join(PLOT_KEYS)}, got {json.dumps(plot)[:80]}"])
    errs = [f"plot.{k}: unknown key (plot has {', '.join(PLOT_KEYS)})" for k in plot if k not in PLOT_KEYS]
    for k in ("x", "y"):
        if not isinstance(plot.get(k), str):
            errs.append(f"plot.{k}: missing or not a text (a column: a vary path or a summary field)")
    if isinstance(plot.get("x"), str) and plot["x"] not in paths:
        errs.append(f"plot.x: '{plot['x']}' is not one of the vary paths ({', '.join(paths) or 'none'})")
    color = plot.get("color")
    if color is not None and color not in paths:
        errs.append(f"plot.color: {json.dumps(color)} is not one of the vary paths ({', '.join(paths) or 'none'})")
    for k in ("logx", "logy"):
        if k in plot and not isinstance(plot[k], bool):
            errs.append(f"plot.{k}: {json.dumps(plot[k])} must be true or false")
    if errs:
        raise SweepError(errs)
    return {"x": plot["x"], "y": plot["y"], "color": color, "logx": bool(plot.get("logx", False)),
            "logy": bool(plot.get("logy", False))}


def resolve_column(name: str, columns: list[str], where: str) -> str:
    """A column, or a group of the summary (e.g. 'settling_time') standing for its first column."""
    if name in columns:
        return name
    group = [c for c in columns if c.startswith(name + ".")]
    if group:
        return group[0]
    raise SweepError([f"{where}: '{name}' is not a column of the results (e.g. converged, final.shape_error, "
                      "settling_time.1e-2, analysis.heading_loop_spectral_radius, or a vary path)"])


# ---------------------------------------------------------------- one run -> one flat row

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
    from .analysis import analyze
    from .controller import Controller
    from .metrics import summarize
    from .scenario import scenario_from_dict
    from .simulate import Simulation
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


# ---------------------------------------------------------------- the journal (resume)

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


# ---------------------------------------------------------------- Dask

class EngineWarmup(WorkerPlugin):
    """A Dask worker plugin: import the engine and load (or compile) its numba kernels once per worker,
    when the worker starts, by a 1-step run of the paper-sized case, so no run pays for it."""
    name = "formation-designer-engine"
    idempotent = True

    def setup(self, worker=None) -> None:
        """Called by each worker once (also by workers that join later)."""
        warm_up()

    def teardown(self, worker=None) -> None:
        """Nothing to release."""


_WARM = {"count": 0}


def warm_up() -> int:
    """Import the engine and run one step of a small case with the compiled backend; returns how many
    times this process has done so (1 after the first call: it is done once)."""
    if _WARM["count"] == 0:
        from .simulate import Simulation  # noqa: F401 - the import is the point
        data = {"schema_version": 1, "name": "warm-up", "duration": 0.1,
                "leader": {"pose": [0, 0, 0], "v": 0.4, "omega": 0.2},
                "followers": [{"pose": [0.3, 0, 0], "offset": [0.25, 0]}, {"pose": [0, 0.3, 0], "offset": [0, 0.25]}],
                "graph": {"A": [[0, 1], [0, 0]], "B": [0, 1]}}
        for scheme in ("exchange", "hold"):
            data["coordination"] = {"scheme": scheme}
            simulate_preset(json.dumps(data))
        _WARM["count"] += 1
    return _WARM["count"]


def connect(scheduler: str | None, workers: int | None):
    """(client, cluster or None): connected to scheduler, or a new local cluster of processes."""
    from distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler, timeout="10s"), None
    n = workers or os.cpu_count() or 1
    # its HTTP server (health, and the dashboard if bokeh is installed) on a free port of 127.0.0.1: the
    # default :8787 of all interfaces may be taken, and nothing here should listen beyond this machine
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                           host="127.0.0.1", silence_logs=40)
    return Client(cluster), cluster


def run_plan(plan: Plan, *, scheduler: str | None = None, workers: int | None = None, client=None,
             journal=None, keep: bool = False, progress: Callable[[int, int], None] | None = None,
             on_result: Callable[[Variant, dict], None] | None = None) -> list[dict]:
    """Run a plan's variants; their full rows, in the plan's order.

    Where: ``client`` (a distributed.Client), else the cluster at ``scheduler``, else ``workers`` = 0:
    this process, one run after another, else a local cluster of ``workers`` processes (None: one per
    core), stopped at the end. ``journal``: a file of finished rows, read first (those runs are not run
    again) and appended to as runs finish. ``progress(done, total)`` after each run; ``on_result(variant,
    run_variant's dict)`` for each run done now (e.g. to keep its files). Identical variants run once.
    """
    done: dict[str, dict] = read_journal(journal) if journal is not None else {}
    todo: dict[str, Variant] = {}
    for v in plan.variants:
        if v.run_id not in done and v.run_id not in todo:
            todo[v.run_id] = v
    total = len({v.run_id for v in plan.variants})
    n_done = total - len(todo)
    if progress:
        progress(n_done, total)
    f = open(journal, "a", encoding="utf-8") if journal is not None else None   # noqa: SIM115 - closed below

    def finish(v: Variant, out: dict) -> None:
        nonlocal n_done
        done[v.run_id] = out["row"]
        if f is not None and not _transient(out["row"]):
            _append(f, v.run_id, out["row"])
        if on_result:
            on_result(v, out)
        n_done += 1
        if progress:
            progress(n_done, total)

    try:
        if todo and client is None and workers == 0 and not scheduler:
            for v in todo.values():
                finish(v, run_variant(v.preset_json, keep))
        elif todo:
            own = None
            if client is None:
                client, own = connect(scheduler, workers)
            try:
                _run_dask(client, todo, keep, finish)
            finally:
                if own is not None:
                    client.close()
                    own.close()
    finally:
        if f is not None:
            f.close()
    return [full_row(v, done[v.run_id]) for v in plan.variants]


def _transient(row: dict) -> bool:
    """A row whose error came from the cluster (a lost worker), not from the run: not journaled, so retried."""
    return bool(row.get("error")) and str(row["error"]).startswith("cluster: ")


RETRIES = 2     # times a run whose task failed on the cluster (a worker lost) is submitted again


def _run_dask(client, todo: dict[str, Variant], keep: bool, finish) -> None:
    """Run todo's variants on the cluster, finish(variant, run_variant's dict) each as it ends. run_variant
    never raises, so a task that fails was lost by the cluster (a worker died, the task was killed): it is
    submitted again up to RETRIES times, then its row says why (and, not journaled, a resume retries it)."""
    from distributed import as_completed
    client.register_plugin(EngineWarmup())
    token = uuid.uuid4().hex[:8]    # keys unique to this call: a key the scheduler still holds is not re-run
    tries = dict.fromkeys(todo, 0)

    def submit(rid: str, v: Variant):
        key = f"formation-run-{rid}-{token}" + (f"-retry{tries[rid]}" if tries[rid] else "")
        return client.submit(run_variant, v.preset_json, keep, key=key, pure=False)
    futures = {submit(rid, v): v for rid, v in todo.items()}
    try:
        pending = as_completed(list(futures))
        for fut in pending:
            v = futures.pop(fut)
            try:
                out = fut.result()
            except Exception as e:  # noqa: BLE001 - a worker lost, the task killed: again, then the row says so
                if tries[v.run_id] < RETRIES:
                    tries[v.run_id] += 1
                    again = submit(v.run_id, v)
                    futures[again] = v
                    pending.add(again)
                    fut.release()
                    continue
                out = {"row": {"error": f"cluster: {type(e).__name__}: {e}", "run_wall_s": None, "worker": None},
                       "summary": None, "result": None}
            finish(v, out)
            fut.release()
    except BaseException:
        client.cancel(list(futures))
        raise


def to_frame(rows: Iterable[dict], columns: list[str] | None = None):
    """The rows as a pandas DataFrame, columns in the plan's order (any others after them)."""
    import pandas as pd
    rows = list(rows)
    df = pd.DataFrame(rows)
    if columns:
        order = [c for c in columns if c in df.columns] + [c for c in df.columns if c not in columns]
        df = df.reindex(columns=order)
    return df


def sweep(spec, *, scheduler: str | None = None, workers: int | None = None, client=None, journal=None,
          search=(), progress: Callable[[int, int], None] | None = None):
    """Run a sweep spec (dict or JSON text; see the module docstring) -> pandas.DataFrame, one row per run.

    Default: a local Dask cluster, one worker process per core (``workers`` to choose; 0: in this
    process); ``scheduler='tcp://host:8786'`` or ``client``: an existing cluster. Raises SweepError
    (nothing run) for a bad spec or variant.
    """
    plan = parse_spec(spec, search)
    rows = run_plan(plan, scheduler=scheduler, workers=workers, client=client, journal=journal, progress=progress)
    return to_frame(rows, plan.columns)


# ---------------------------------------------------------------- the plot's numbers

Z95 = 1.959963984540054     # the standard normal's 97.5 % quantile
NULL = "null"               # a varied value of null in the plot's table (its JSON spelling)


def plot_table(df, plot: dict, paths: list[str] | None = None):
    """The points of a plot request: one row per line and x with y's mean, its 95 % interval and n.

    A line is one combination of the varied values other than x (``paths``: the vary paths; default
    x and color), so that nothing varied is averaged over except the samples. y's finite values over
    the samples of a point are averaged (booleans as 0/1: the fraction); the interval is Student's t
    for a mean (n > 1) and Wilson's score interval for a fraction, so that "all 20 converged" is not
    reported as certain. With one sample lo = hi = the value. Columns: line (e.g. 'coordination.scheme =
    hold, duration = 30'), color (the color path's value, or None), x, mean, lo, hi, n (finite values),
    runs (rows).
    """
    import pandas as pd
    from scipy import stats

    x, y, color = plot["x"], plot["y"], plot.get("color")
    paths = list(paths) if paths is not None else [p for p in (color, x) if p]
    others = ([color] if color else []) + [_vary_column(p) for p in paths if p not in (x, color)]
    out = []
    keys = [*others, x]
    # a varied value of null (an optional field left empty, e.g. network.range) is a line and a point of its
    # own, named as the spec wrote it; grouping on a missing value would drop or mislabel it
    df = df.assign(**{k: df[k].astype(object).where(df[k].notna(), NULL) for k in keys if k in df})
    for key, g in df.groupby(keys, sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        col = g[y] if y in g else pd.Series([], dtype=float)
        is_bool = col.dropna().map(lambda v: isinstance(v, (bool, np.bool_))).all() and col.notna().any()
        vals = pd.to_numeric(col, errors="coerce").astype(float).to_numpy()
        vals = vals[np.isfinite(vals)]
        n = len(vals)
        mean = float(vals.mean()) if n else math.nan
        lo = hi = mean
        if n > 1 and is_bool:
            p, z = mean, Z95
            c = (p + z * z / (2 * n)) / (1 + z * z / n)
            h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
            lo, hi = c - h, c + h
        elif n > 1:
            h = float(stats.t.ppf(0.975, n - 1) * vals.std(ddof=1) / math.sqrt(n))
            lo, hi = mean - h, mean + h
        line = ", ".join(f"{k} = {v}" for k, v in zip(others, key[:-1], strict=True))
        out.append({"line": line, "color": key[0] if color else None, "x": key[-1], "mean": mean, "lo": lo,
                    "hi": hi, "n": n, "runs": len(g)})
    return pd.DataFrame(out, columns=["line", "color", "x", "mean", "lo", "hi", "n", "runs"])
