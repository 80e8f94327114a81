"""Contacts from stale information on a lossy network (issue 21, item 4; core/safety_stale.py), counted on
the rows of trajectory.csv as a user would count them."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from csv_util import csv_contacts

from app.outputs.files import trajectory_csv
from core import load_preset
from core.metrics import safety_text, summarize
from core.safety import Contacts
from core.safety_stale import message_ages, stale_block, stale_contacts
from core.simulate import Simulation

PRESETS = Path(__file__).resolve().parents[1] / "presets"
# one of the 28 placements of docs/SAFETY.md ("On an imperfect network"): the obstacle on R5's path late
# in the run, where the leader's own path also runs through it (the leader does not avoid)
PLACE = {"radius": 0.05, "avoid": True, "obstacles": [{"center": [2.3825, 2.4465], "radius": 0.08}]}


def _new(text: str) -> dict:
    """Robot pairs whose contact begins after t = 0, from trajectory.csv's rows."""
    return {p: k for p, k in csv_contacts(text, PLACE["radius"]).items() if k > 0}


def test_the_lossy_runs_extra_contact_is_counted_as_stale_on_trajectory_csv():
    lossy_sc = load_preset(PRESETS / "paper-lossy.json").with_preset_changes(safety=PLACE)
    lossy = Simulation(lossy_sc).run()
    perfect = Simulation(lossy_sc.with_preset_changes(network=None)).run()
    new_lossy, new_perfect = _new(trajectory_csv(lossy)), _new(trajectory_csv(perfect))
    assert new_perfect == {}
    assert new_lossy == {("L", "R5"): 291}                 # R5 squeezed between the obstacle and the leader
    s = summarize(lossy)["safety"]
    assert s["stale_contacts"] == 1
    (hit,) = s["stale_contact_list"]
    assert hit["robots"] == ["R5", "the leader"] and hit["t"] == lossy.t[291]
    # R5 hears only R2: the message it used in period 290 was sent in period 286
    log = [row for row in lossy.network["log"] if row[0] == 290][0]
    assert hit["age"] == 4 == int(log[5][log[2] == 4].max())
    # what is left once the stale ones are set apart is no more than on the perfect network
    assert len(new_lossy) - s["stale_contacts"] <= len(new_perfect)
    assert "1 contact began after a plan made on stale messages (first R5 and the leader at 29.10 s, a " \
           "message 4 periods old)" in safety_text(s)
    assert "stale_contacts" not in summarize(perfect)["safety"]


def test_message_ages_take_the_oldest_message_of_each_receiver():
    src, dst = np.array([5, 0, 1]), np.array([0, 1, 1])
    log = [(0, src, dst, None, None, np.array([0, 0, 0]), None),
           (1, src, dst, None, None, np.array([2, 1, 3]), None),
           (2, src, dst, None, None, np.array([3, 0, 0]), None)]
    ages = message_ages(log, 3, 2)
    assert ages.tolist() == [[0, 0], [2, 3], [3, 0]]


def _contacts(pairs, hits, M=2, n=4):
    return Contacts(t=np.arange(n) * 0.1, radius=0.05, pair_distance=np.zeros(n), clearance=np.zeros(n),
                    pairs=pairs, hits=hits, M=M)


def test_stale_contacts_by_hand():
    ages = np.array([[0, 0], [0, 2], [1, 0]])               # periods 0..2, followers R1, R2
    c = _contacts({(0, 1): 2, (0, 2): 3, (1, 2): 0}, {(0, 0): 1, (1, 0): 2})
    found = stale_contacts(c, ages)
    # (0, 1) at sample 2: period 1, R2 used a message 2 periods old; (0, 2) at 3: R1 1 period old;
    # (1, 2) at the start is not a contact that begins during the run; hits: R1 at 1 (period 0, fresh),
    # R2 at 2 (period 1, age 2)
    assert found == [{"robots": ["R1", "R2"], "t": 0.2, "age": 2},
                     {"robots": ["R2", "obstacle 1"], "t": 0.2, "age": 2},
                     {"robots": ["R1", "the leader"], "t": 0.30000000000000004, "age": 1}]
    assert stale_contacts(c, np.zeros((3, 2), dtype=np.int64)) == []


def test_a_perfect_network_and_a_lossy_run_without_bodies_have_no_stale_keys():
    """The neutral default: without a network (or without a safety section) the summary has none of the
    new keys, so it is what it was, bit for bit."""
    bodies = Simulation(load_preset(PRESETS / "paper-bodies.json")).run()
    s = summarize(bodies)["safety"]
    assert not {"stale_contacts", "stale_contact_list"} & set(s)
    assert stale_block(bodies, Contacts(t=bodies.t, radius=0.05, pair_distance=np.zeros(1), clearance=np.zeros(1),
                                        pairs={}, hits={}, M=bodies.scenario.M)) == {}
    lossy = Simulation(load_preset(PRESETS / "paper-lossy.json").with_preset_changes(duration=2.0)).run()
    assert "stale_contacts" not in summarize(lossy)["safety"]
