"""`formation-designer bench --network` (section 1b): the on/off ratios and their judgement against the 2x
target of issue 22, on wall time and on CPU time."""
from __future__ import annotations

import time

import core
from app.bench import network
from app.bench.measure import _run
from app.paths import default_preset


def _busy(seconds: float) -> None:
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_each_ratio_is_the_on_runs_median_over_the_off_runs_on_wall_and_cpu(monkeypatch):
    # a stand-in run whose CPU cost is known: 10 ms off, 15 ms with a network on, 40 ms for the numpy path;
    # each returns a real (short) run so that the shape error column is the run's own
    short = core.load_preset(default_preset()).with_preset_changes(duration=0.3)
    real = _run(short)
    cost = {"auto": lambda sc: 0.03 if sc.network is not None and sc.network.loss > 0 else
            (0.015 if sc.network is not None else 0.01), "numpy": lambda sc: 0.04}

    def run(sc, backend):
        if sc.duration > 1.0:            # the timed runs (the warm-up runs are 0.3 s long)
            _busy(cost[backend](sc))
        return real

    rows = network.network_pairs(3, run)
    by = {(r["case"], r["backend"]): r for r in rows}
    off = by[("network off (perfect)", "compiled")]
    assert off["ratio"] is None and off["met"] == "-"
    delivered = by[("on: all delivered", "compiled")]
    assert abs(delivered["cpu_ratio"] - 1.5) < 0.3 and delivered["met"] == "yes"
    lossy = by[("on: loss 0.3", "compiled")]
    assert abs(lossy["cpu_ratio"] - 3.0) < 0.6 and lossy["met"] == "NO"        # over 2x on CPU: not met
    ref = by[("on: loss 0.3", "numpy")]
    assert ref["met"] == "-" and ref["target"] == "-"                          # the reference is not judged
    assert all(r["shape_error_m"] == core.metrics.summarize(real)["final"]["shape_error"] for r in rows)
