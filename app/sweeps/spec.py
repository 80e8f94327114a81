"""Reading a sweep spec: every key checked, the vary paths checked against the preset schema, the grid
expanded into its variants, each validated before anything runs."""
from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel

from core.preset import MAX_ERRORS, Preset, PresetError
from core.preset_io import parse_preset, read_preset

from .plan import Plan, SweepError, Variant, _set, _value_text, perturb_poses, run_id, sample_seed
from .runs import _row_columns

SPEC_KEYS = ("base", "vary", "samples", "perturb", "seed", "plot")
PERTURB_KEYS = ("start_xy", "start_theta")
PLOT_KEYS = ("x", "y", "color", "logx", "logy")
MAX_RUNS = 100_000          # runs in one sweep at most (the grid is expanded and validated up front)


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
    spec, vary, samples, seed, amp = _top_level(spec)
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
    variants = _expand(base, values, samples, seed, amp)
    norm = {"base": spec["base"], "vary": vary, "samples": samples, "perturb": amp, "seed": seed}
    if plot is not None:
        norm["plot"] = plot
    plan = Plan(spec=norm, base=base, paths=list(values), variants=variants, plot=plot, samples=samples)
    plan.columns = _row_columns(plan)
    if plot is not None and "error" not in plan.columns[-1:]:      # known columns: check y now
        plot["y"] = resolve_column(plot["y"], plan.columns, "plot.y")
    return plan


def _top_level(spec) -> tuple[dict, dict, int, int, dict[str, float]]:
    """(spec, vary, samples, seed, perturbation amplitudes) of a spec whose top-level keys are all valid;
    raises SweepError listing every problem among them."""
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
    amp = _perturbation(spec.get("perturb", {}), errs)
    if samples > 1 and not _perturbed(amp):
        errs.append(f"samples: {samples} samples without perturb.start_xy or perturb.start_theta would be "
                    f"{samples} identical runs; set a perturbation")
    if errs:
        raise SweepError(errs)
    return spec, vary, samples, seed, amp


def _perturbation(perturb, errs: list[str]) -> dict[str, float]:
    """The amplitudes {start_xy [m], start_theta [rad]} of a spec's perturb (0: none); problems added to errs."""
    amp = {"start_xy": 0.0, "start_theta": 0.0}
    if not isinstance(perturb, dict):
        errs.append(f"perturb: expected an object with {', '.join(PERTURB_KEYS)}, got {json.dumps(perturb)[:80]}")
        return amp
    for k, v in perturb.items():
        if k not in PERTURB_KEYS:
            errs.append(f"perturb.{k}: unknown key (perturb has {', '.join(PERTURB_KEYS)})")
        elif not (_number(v) and v >= 0):
            errs.append(f"perturb.{k}: {json.dumps(v)} must be a number >= 0 (m for start_xy, rad for "
                        "start_theta)")
        else:
            amp[k] = float(v)
    return amp


def _perturbed(amp: dict[str, float]) -> bool:
    return amp["start_xy"] > 0 or amp["start_theta"] > 0


def _sample_data(data: dict, seed: int, amp: dict[str, float]) -> dict:
    """A copy of a variant's preset data with the followers' start poses perturbed (sample seed ``seed``)."""
    d = json.loads(json.dumps(data))
    poses = np.array([f["pose"] for f in d["followers"]], dtype=float) \
        if isinstance(d.get("followers"), list) and all(isinstance(f, dict) and "pose" in f
                                                        for f in d["followers"]) else None
    if poses is not None and poses.ndim == 2 and poses.shape[1] == 3:
        new = perturb_poses(poses, seed, amp["start_xy"], amp["start_theta"])
        for f, pose in zip(d["followers"], new.tolist(), strict=True):
            f["pose"] = pose
    return d


def _expand(base: Preset, values: dict[str, list], samples: int, seed: int, amp: dict[str, float]) -> list[Variant]:
    """The grid of values x samples as validated variants (samples innermost); raises SweepError listing the
    first MAX_ERRORS problems of the variants that are not valid presets."""
    data0 = base.model_dump(mode="json")
    perturbed = _perturbed(amp)
    seeds = [sample_seed(seed, s) for s in range(samples)]
    variants: list[Variant] = []
    errs: list[str] = []
    for combo in itertools.product(*values.values()):
        chosen = dict(zip(values, combo, strict=True))
        data = json.loads(json.dumps(data0))
        for p, v in chosen.items():
            _set(data, p, v)
        for s in range(samples):
            try:
                preset = parse_preset(_sample_data(data, seeds[s], amp) if perturbed else data)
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
    return variants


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
