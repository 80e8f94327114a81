"""Section 5 (and `bench --avoidance`): what avoiding contacts (core.safety) costs per step."""
from __future__ import annotations

import os

import core
from core.metrics import summarize

from .measure import PRESETS, _median_time, _stepped
from .tables import _with_ratio, table


def avoidance(repeats, sizes):
    """Section 5: per-step cost of the safety filter, side by side with the same design without it."""
    rows = []
    base = core.load_preset(PRESETS / "paper-bodies.json")
    core.Simulation(base.with_preset_changes(duration=0.3)).run()       # compile the kernel outside the timings
    for label, sc in (("paper, no safety section", base.with_preset_changes(safety=None)),
                      ("paper-bodies, avoid off", base.with_preset_changes(safety={"avoid": False})),
                      ("paper-bodies, avoid on", base)):
        t, r = _median_time(lambda sc=sc: core.Simulation(sc).run(), repeats)
        sf = summarize(r)["safety"]
        rows.append({"case": label, "M": sc.M, "per_step_ms": 1e3 * t / r.steps, "run_s": t, "start_contacts": 0,
                     "cpu_ms": None, "target": None,
                     "contacts": sf["collisions"] + sf["obstacle_hits"], "min_gap_m": sf["min_pair_distance"],
                     "avoided_steps": int(r.avoided.any(axis=1).sum()), "max_slack_m": float(r.slack.max())})
    for M in sizes:
        path = PRESETS / f"swarm-tree-{M}.json"
        if not path.exists():
            continue
        plain = core.load_preset(path)
        steps = 20 if M < 1000 else 10
        for label, sc in ((f"tree-{M}, no safety section", plain),
                          (f"tree-{M}, radius 0.1, avoid off", plain.with_preset_changes(
                              safety={"radius": 0.1, "avoid": False})),
                          (f"tree-{M}, radius 0.1, avoid on", plain.with_preset_changes(
                              safety={"radius": 0.1, "avoid": True})),
                          (f"tree-{M}, radius 0.1, avoid on, each robot alone", plain.with_preset_changes(
                              safety={"radius": 0.1, "avoid": True, "solve": "each"}))):
            ms, sim, cpu = _stepped(sc, steps)
            r = sim.result()
            sf = summarize(r)["safety"]
            start = summarize(core.Simulation(sc).result())["safety"]
            rows.append({"case": label, "M": M, "per_step_ms": ms, "run_s": None, "cpu_ms": cpu,
                         "target": "<= 2" if label.endswith("avoid on") else None,
                         "start_contacts": start["collisions"] + start["obstacle_hits"],
                         "contacts": sf["collisions"] + sf["obstacle_hits"], "min_gap_m": sf["min_pair_distance"],
                         "avoided_steps": int(r.avoided.any(axis=1).sum()), "max_slack_m": float(r.slack.max())})
    return _with_ratio(rows)


AVOIDANCE_COLUMNS = [("case", "case"), ("M", "M"), ("per_step_ms", "per step [ms]"),
                     ("ratio", "vs no section"), ("cpu_ms", "CPU per step [ms]"), ("cpu_ratio", "CPU vs no section"),
                     ("target", "target"), ("start_contacts", "in contact at t=0"), ("contacts", "contacts"),
                     ("min_gap_m", "closest centres [m]"), ("avoided_steps", "steps filtered"),
                     ("max_slack_m", "max slack [m]")]


def avoidance_main(a) -> int:
    """`formation-designer bench --avoidance`: section 5 alone (the safety filter's cost, side by side)."""
    rows = avoidance(a.repeats or (2 if a.quick else 5), (100,) if a.quick else (100, 1000))
    print(table(rows, AVOIDANCE_COLUMNS, "5. Avoiding contacts (core.safety): the same design with and without, "
                f"per step (1-min load average {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores)"), flush=True)
    return 0
