"""Pins for the sweep modules' survivors of the seeded mutation sample (issue 22; docs/SWEEPS.md "Mutation
testing"), each asserting what a user gets from the sweep, in this process (no cluster)."""
from __future__ import annotations

import math
from pathlib import Path

from app import sweeps

ROOT = Path(__file__).resolve().parents[1]
HOLD = ROOT / "presets" / "paper-hold.json"
TIMES = {"run_wall_s", "wall_time_s", "worker"}       # the columns that differ between two runs of one preset


def _null(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def _same(a, b) -> bool:
    """Equal, or both missing (the table holds a missing number as NaN, a row as None)."""
    return (_null(a) and _null(b)) or a == b


def test_sweep_in_this_process_is_the_table_of_the_plans_runs(tmp_path):
    spec = {"base": str(HOLD), "vary": {"mpc.R": [10, 1000], "duration": [0.3]}}
    df = sweeps.sweep(spec, workers=0, journal=tmp_path / "runs.jsonl")
    plan = sweeps.parse_spec(spec)
    rows = sweeps.run_plan(plan, workers=0)
    assert list(df.columns) == [c for c in plan.columns if c in df.columns] and len(df) == 2
    assert list(df["mpc.R"]) == [10, 1000] and list(df["run_id"]) == [v.run_id for v in plan.variants]
    for got, want in zip(df.to_dict("records"), rows, strict=True):
        assert {k for k in got if not _same(got[k], want.get(k))} <= TIMES
    assert df["error"].isna().all() and (df["final.shape_error"] > 0).all()
    # the journal holds both runs: a second sweep reads them back instead of running again
    assert set(sweeps.read_journal(tmp_path / "runs.jsonl")) == set(df["run_id"])
