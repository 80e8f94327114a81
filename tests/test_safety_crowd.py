"""The bundled crowd (presets/crowd-grid-36.json, issue 21): counted on the rows of trajectory.csv, as a
user would count them, with the speeds checked against the preset's own (real robot) limits."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from csv_util import csv_contacts, csv_speeds

from core import load_preset, simulate
from core.metrics import summarize

ROOT = Path(__file__).resolve().parents[1]
CROWD = ROOT / "presets" / "crowd-grid-36.json"


def test_the_crowd_preset_has_real_limits_and_paths_that_cross():
    sc = load_preset(CROWD)
    assert sc.v_max == 1.0 and sc.v_min == -1.0 and sc.M == 36 and sc.safety.gamma < 1
    start = sc.poses[:, :2] - sc.leader_pose[:2]
    slot = np.asarray(sc.offsets)
    # every follower starts off its slot, and no two paths are head-on (start and slot swapped)
    assert (np.hypot(*(start - slot).T) > 0.1).all()
    ang = np.degrees(np.arctan2(start[:, 1], start[:, 0]) - np.arctan2(slot[:, 1], slot[:, 0])) % 360
    assert np.allclose(ang, 45.0)
    d = np.hypot(*(start[:, None] - slot[None]).transpose(2, 0, 1))
    assert not (np.isclose(d, 0, atol=1e-6) & np.isclose(d.T, 0, atol=1e-6)).any()


def test_the_crowd_passes_through_itself_with_no_new_contact_on_trajectory_csv():
    from app.outputs.files import trajectory_csv
    sc = load_preset(CROWD)
    on = simulate(sc)
    text = trajectory_csv(on)
    assert not csv_contacts(text, sc.safety.radius)       # none at all: not at the start, not later
    v = csv_speeds(text)
    assert len(v) == 36 * (len(on.t) - 1) and (np.abs(v) <= sc.v_max + 1e-9).all()
    assert np.abs(v).max() > 0.9                          # the limits matter: the crowd runs near them
    s = summarize(on)
    assert s["violations"] == 0 and s["safety"]["avoidance"]["slack_steps"] == 0
    off = sc.with_preset_changes(safety={"radius": sc.safety.radius, "avoid": False, "gamma": sc.safety.gamma})
    off_text = trajectory_csv(simulate(off))
    new_off = {p: k for p, k in csv_contacts(off_text, sc.safety.radius).items() if k > 0}
    assert len(new_off) >= 10, new_off                    # a real crowd: without avoidance they touch
    settle_off = summarize(simulate(off))["settling_time"]["1e-2"]
    assert math.isfinite(s["settling_time"]["1e-2"]) and s["settling_time"]["1e-2"] <= settle_off + 2.0
