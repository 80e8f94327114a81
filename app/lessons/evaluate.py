"""Evaluating a lesson's checks on a design: design quantities from the preset and core.analysis (no
simulation), run quantities from one simulation per design (cached), through core's public functions."""
from __future__ import annotations

import hashlib
from collections import OrderedDict
from typing import Any

from core.analysis import analyze
from core.metrics import summarize
from core.preset import Preset
from core.scenario import Scenario
from core.simulate import simulate

from .model import Check
from .quantities import QUANTITIES, compare

CACHE_SIZE = 32


def design_values(p: Preset) -> dict[str, Any]:
    """The design quantities (app.lessons.quantities) of a preset, from core.analysis.analyze."""
    an = analyze(Scenario.from_preset(p))
    return {"spanning_tree": an.spanning_tree, "unreachable": list(an.unreachable),
            "rho": an.heading_loop_spectral_radius, "scheme": p.coordination.scheme, "N": p.mpc.N,
            "N_u": p.mpc.Nu, "Q": p.mpc.Q, "R": p.mpc.R, "followers": len(p.followers)}


def run_values(summary: dict, spanning_tree: bool) -> dict[str, Any]:
    """The run quantities from a run's summary (core.metrics.summarize) and the design's spanning tree."""
    found = [summary.get("time_without_spanning_tree"), (summary.get("network") or {}).get(
        "time_without_spanning_tree")]
    gaps = [float(g) for g in found if g is not None]
    if not gaps:            # one graph throughout
        gaps = [0.0 if spanning_tree else summary["duration_s"]]
    safety = summary["safety"]
    return {"converged": summary["converged"], "settling_time": summary["settling_time"]["1e-2"],
            "final_shape_error": summary["final"]["shape_error"],
            "new_contacts": safety["new_collisions"] + safety["new_obstacle_hits"],
            "time_without_spanning_tree": max(gaps),
            "cut_off": bool((summary.get("cut_off") or {}).get("followers"))}


class Evaluator:
    """Values of the quantities of designs, cached per design (its canonical JSON): a run quantity
    simulates the design once; the design quantities never simulate."""

    def __init__(self):
        self._design: OrderedDict[str, dict] = OrderedDict()
        self._run: OrderedDict[str, dict] = OrderedDict()
        self.simulations = 0

    @staticmethod
    def _key(p: Preset) -> str:
        return hashlib.sha256(p.to_json().encode()).hexdigest()

    @staticmethod
    def _keep(cache: OrderedDict, key: str, value: dict) -> dict:
        cache[key] = value
        while len(cache) > CACHE_SIZE:
            cache.popitem(last=False)
        return value

    def values(self, p: Preset, names: set[str]) -> dict[str, Any]:
        """The named quantities of design p (only the design ones unless a run quantity is named)."""
        key = self._key(p)
        out = self._design.get(key) or self._keep(self._design, key, design_values(p))
        if any(QUANTITIES[n].run for n in names):
            run = self._run.get(key)
            if run is None:
                sc = Scenario.from_preset(p)
                self.simulations += 1
                run = self._keep(self._run, key, run_values(summarize(simulate(sc), analyze(sc)),
                                                            out["spanning_tree"]))
            out = {**out, **run}
        return {n: out[n] for n in names}

    def remember_run(self, p: Preset, result) -> None:
        """Take the run quantities of design p from a whole run made elsewhere (the page's predictor), so
        that a run check does not simulate again."""
        sc = Scenario.from_preset(p)
        design = self.values(p, {"spanning_tree"})
        self._keep(self._run, self._key(p), run_values(summarize(result, analyze(sc)), design["spanning_tree"]))

    def has_run(self, p: Preset) -> bool:
        """Whether the run quantities of design p are known (so a run check reads them without simulating)."""
        return self._key(p) in self._run

    def passes(self, check: Check, p: Preset) -> tuple[bool, dict[str, Any]]:
        """(whether design p passes the check, the values it read)."""
        vals = self.values(p, check.quantities())
        return holds(check, vals), vals


def holds(check: Check, vals: dict[str, Any]) -> bool:
    """Whether the check holds for these quantity values."""
    if check.quantity is not None:
        return compare(vals[check.quantity], check.op or "==", check.value)
    if check.all is not None:
        return all(holds(c, vals) for c in check.all)
    return any(holds(c, vals) for c in check.any or [])


def failing(check: Check, vals: dict[str, Any]) -> list[str]:
    """The comparisons that do not hold, with the values read: ["rho < 1 (rho = 1.65)", ...]."""
    if check.quantity is not None:
        return [] if holds(check, vals) else [f"{check.text()} ({check.quantity} = {vals[check.quantity]!r})"]
    subs = check.all if check.all is not None else check.any or []
    parts = [x for c in subs for x in failing(c, vals)]
    return parts if not holds(check, vals) else []
