"""The paper's case over imperfect networks: a Markdown table of final shape error, settling time and
divergence at each loss (independent and bursty at the same mean) and delay (docs/NETWORK.md).

    python -m app.sweeps.network_sweep [PRESET] [--seed S] [--duration S]
"""
from __future__ import annotations

import argparse
import sys

from core.metrics import summarize
from core.scenario import load_preset
from core.simulate import Simulation

DEFAULT = "presets/paper-section-vi.json"
CASES = ([(0.0, 1.0, 0)] + [(loss, burst, 0) for loss in (0.1, 0.3, 0.5) for burst in (1.0, 4.0)]
         + [(0.0, 1.0, d) for d in (1, 2, 3)])


def rows(sc, seed: int, cases=CASES):
    """One summary row per (loss, burst, delay): the network section {loss, burst, delay, seed}."""
    for loss, burst, delay in cases:
        s = summarize(Simulation(sc.with_preset_changes(
            network={"loss": loss, "burst": burst, "delay": delay, "seed": seed})).run())
        net = s.get("network") or {"lost_fraction": 0.0, "max_age": 0, "time_without_spanning_tree": 0.0}
        yield loss, burst, delay, s, net


def main(argv=None) -> int:
    """Print the table (one row per case) on stdout; returns the exit code."""
    ap = argparse.ArgumentParser(prog="python -m app.sweeps.network_sweep", description=__doc__)
    ap.add_argument("preset", nargs="?", default=DEFAULT)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--duration", type=float, default=None)
    a = ap.parse_args(argv)
    sc = load_preset(a.preset)
    if a.duration is not None:
        sc = sc.with_preset_changes(duration=a.duration)
    print(f"{sc.preset.name}, scheme '{sc.scheme}', R = {sc.R:g}, {sc.duration:g} s, seed {a.seed}\n")
    print("| loss | burst | delay | lost (counted) | max age | no spanning tree (s) | final shape error (m) "
          "| settles < 1e-2 at (s) | diverged |")
    print("|---|---|---|---|---|---|---|---|---|")
    for loss, burst, delay, s, net in rows(sc, a.seed):
        st = s["settling_time"]["1e-2"]
        print(f"| {loss:g} | {burst:g} | {delay} | {net['lost_fraction']:.3f} | {net['max_age']} | "
              f"{net['time_without_spanning_tree']:.1f} | {s['final']['shape_error']:.3g} | "
              f"{'never' if st is None else f'{st:.1f}'} | {'yes' if s['diverged'] else 'no'} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
