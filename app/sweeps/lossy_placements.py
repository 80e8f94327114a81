"""Issue 21 item 4's measurement (docs/SAFETY.md, "On an imperfect network"): paper-lossy with bodies
(r = 0.05 m, avoid on) and one obstacle (r = 0.08 m) at 28 placements of each of two sets, on the lossy
network and on the perfect one (the `network` section removed). Prints the contacts that begin after
t = 0 per placement and the totals, as Markdown.

    python -m app.sweeps.lossy_placements [--set A|B|both]

Set A: the obstacle at follower R(k mod 5 + 1)'s position at t = 1 + k s (k = 0..27) of the perfect run
with bodies and no obstacle. Set B: 28 evenly spaced of that run's follower positions (every 3rd sample
from the 5th) more than 0.18 m from every point of the leader's path.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from app.paths import presets_dir
from core.safety import SafetySpec, contacts, robot_name
from core.safety_stale import stale_block
from core.scenario import load_preset
from core.simulate import Simulation

BODIES = {"radius": 0.05, "avoid": True}


def placements(which: str) -> list[list[float]]:
    """The 28 obstacle centres (m) of set 'A' or 'B' (module docstring)."""
    perfect = load_preset(presets_dir() / "paper-lossy.json").with_preset_changes(network=None, safety=BODIES)
    ref = Simulation(perfect).run()
    if which == "A":
        pts = [ref.poses[int(round((1.0 + k) / perfect.T)), k % 5, :2] for k in range(28)]
    else:
        lead = ref.leader[:, :2]
        cand = [ref.poses[n, f, :2] for n in range(5, len(ref.t), 3) for f in range(perfect.M)
                if np.hypot(*(lead - ref.poses[n, f, :2]).T).min() > 0.18]
        pts = [cand[q] for q in np.linspace(0, len(cand) - 1, 28).round().astype(int)]
    return [[round(float(p[0]), 4), round(float(p[1]), 4)] for p in pts]


def new_contacts(sc) -> tuple[list[str], int]:
    """Follower contacts (pairs, follower-obstacle) that begin after t = 0, in words, and how many of them
    the summary counts as from stale messages (core.safety_stale)."""
    res = Simulation(sc).run()
    c = contacts(res.t, res.poses, res.leader, SafetySpec.from_preset(sc.preset.safety))
    words = [f"{robot_name(i, c.M)}-{robot_name(j, c.M)} {c.t[k]:.1f} s" for (i, j), k in c.pairs.items() if k > 0]
    words += [f"{robot_name(i, c.M)}-obstacle {c.t[k]:.1f} s" for (i, _), k in c.hits.items() if k > 0 and i < c.M]
    return words, stale_block(res, c).get("stale_contacts", 0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.sweeps.lossy_placements", description=__doc__)
    ap.add_argument("--set", choices=["A", "B", "both"], default="both")
    a = ap.parse_args(argv)
    lossy = load_preset(presets_dir() / "paper-lossy.json")
    for which in ("A", "B") if a.set == "both" else (a.set,):
        print(f"\nSet {which}\n\n| k | obstacle (m) | perfect | lossy | stale |\n|---|---|---|---|---|")
        tot = [0, 0, 0]
        for k, c in enumerate(placements(which)):
            safety = {**BODIES, "obstacles": [{"center": c, "radius": 0.08}]}
            p, _ = new_contacts(lossy.with_preset_changes(network=None, safety=safety))
            q, stale = new_contacts(lossy.with_preset_changes(safety=safety))
            tot = [tot[0] + len(p), tot[1] + len(q), tot[2] + stale]
            print(f"| {k} | ({c[0]}, {c[1]}) | {', '.join(p) or '-'} | {', '.join(q) or '-'} | {stale} |", flush=True)
        print(f"| all | | {tot[0]} | {tot[1]} | {tot[2]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
