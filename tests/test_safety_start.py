"""Overlaps at the start are their own finding (core.safety_report): reported apart from the contacts that
begin during the run, in summary.json, the CLI's summary line and the analysis, with a fix whose distance is
checked by moving the robot; counted from the rows of trajectory.csv."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from csv_util import csv_contacts

from core import scenario_from_dict, simulate
from core.analysis import analyze
from core.metrics import summarize
from core.safety_report import overlaps

ROOT = Path(__file__).resolve().parents[1]
PAPER = json.loads((ROOT / "presets" / "paper-section-vi.json").read_text())
R = 0.05


def crowded(d_start: float = 0.07, **safety) -> dict:
    """The paper's case with bodies; R3 starts d_start m to the leader's left (overlapping for < 0.1)."""
    d = json.loads(json.dumps(PAPER))
    lx, ly, _ = d["leader"]["pose"]
    d["followers"][2]["pose"] = [lx - d_start, ly, 0.0]
    d["safety"] = {"radius": R, **safety}
    d["duration"] = 3.0
    return d




@pytest.mark.parametrize("avoid", [True, False])
def test_a_start_overlap_is_reported_apart_and_matches_trajectory_csv(avoid):
    from app.outputs.files import trajectory_csv
    r = simulate(scenario_from_dict(crowded(avoid=avoid)))
    found = csv_contacts(trajectory_csv(r), R)
    s = summarize(r)["safety"]
    at_start = sorted(p for p, k in found.items() if k == 0)
    later = sorted(p for p, k in found.items() if k > 0)
    assert at_start == [("L", "R3")]
    assert [c["robots"] for c in s["start_contacts"]] == [["R3", "the leader"]]
    assert s["new_collisions"] == len(later) and s["collisions"] == len(found)
    assert s["start_contacts"][0]["distance"] == pytest.approx(0.07, abs=1e-9)
    assert "in contact at the start: R3 and the leader (move R3's start at least 0.030 m away" in s["text"]
    if avoid:
        assert later == [] and "no contact begins during the run" in s["text"]


@pytest.mark.parametrize("d0", [0.0537, 0.07, 0.0999])
def test_the_fix_is_enough_and_a_mm_less_is_not(d0):
    """Moving the robot by the distance the fix names ends the overlap (up to rounding of the sum, 1e-9 m);
    a millimetre less does not."""
    sc = scenario_from_dict(crowded(d0))
    P0 = np.vstack([sc.poses[:, :2], sc.leader_pose[None, :2]])
    (o,) = overlaps(P0, R, sc.safety.centers, sc.safety.radii, sc.M)
    move = o["move"]
    assert move == pytest.approx(np.ceil(round((2 * R - d0) * 1000, 6)) / 1000)
    assert o["fix"] == f"move R3's start at least {move:.3f} m away from the leader"
    for step, apart in ((move + 1e-9, True), (move - 0.001, False)):
        Q = P0.copy()
        Q[2, 0] -= step                       # straight away from the leader
        assert (overlaps(Q, R, sc.safety.centers, sc.safety.radii, sc.M) == []) is apart


def test_a_start_on_an_obstacle_names_the_obstacle_and_the_fix():
    d = crowded(0.5)
    x, y = d["followers"][2]["pose"][:2]
    d["safety"]["obstacles"] = [{"center": [x + 0.1, y], "radius": 0.08}]     # 0.1 < 0.08 + 0.05
    sc = scenario_from_dict(d)
    words = " ".join(analyze(sc).sentences(sc.scheme))
    assert "R3 and obstacle 1 start in contact" in words
    assert "move R3's start at least 0.030 m away from obstacle 1" in words
    s = summarize(simulate(sc.with_preset_changes(duration=0.5)))["safety"]
    assert [c["robots"] for c in s["start_contacts"]] == [["R3", "obstacle 1"]]


def test_the_analysis_warns_with_the_fix_and_a_clean_start_has_none():
    sc = scenario_from_dict(crowded(0.07))
    words = " ".join(analyze(sc).sentences(sc.scheme))
    assert "R3 and the leader start in contact (centres 0.070 m apart)" in words
    assert "move R3's start at least 0.030 m away from the leader" in words
    clean = scenario_from_dict(crowded(0.5))
    assert not any("start in contact" in w for w in analyze(clean).safety_warnings)
    s = summarize(simulate(clean.with_preset_changes(duration=0.5)))["safety"]
    assert s["start_contacts"] == [] and "at the start" not in s["text"]


def test_the_cli_summary_line_tells_the_start_apart(tmp_path):
    f = tmp_path / "crowded.json"
    f.write_text(json.dumps(crowded(0.07, avoid=True)))
    p = subprocess.run([sys.executable, "-m", "app.cli", "run", str(f), "--out", str(tmp_path / "o")], cwd=ROOT,
                       capture_output=True, text=True, check=True)
    line = next(ln for ln in p.stdout.splitlines() if ln.strip().startswith("bodies:") and "contact" in ln)
    assert "in contact at the start: R3 and the leader (move R3's start at least 0.030 m away" in line
    assert "no contact begins during the run" in line
    found = csv_contacts((tmp_path / "o" / "trajectory.csv").read_text(), R)
    assert found == {("L", "R3"): 0}
