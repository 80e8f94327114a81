"""A sweep's plan: its variants (one validated preset each, keyed by a hash of its JSON) and how a grid
point's sample moves the followers' starts (common random numbers: sample s starts alike at every point)."""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.preset import Preset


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
