"""A run predicted from the present (issue 25): a copy of a live Simulation as it is now, which goes on
recording from this sample; what it then computes is what the live run will record, step for step
(the record before now is the past and is not computed again)."""
from __future__ import annotations

import copy

import numpy as np

from .history import Ring
from .simulate import Result, Simulation


def from_present(sim: Simulation) -> Simulation:
    """A Simulation at sim's step k with sim's state (poses (M, 3), leader (3,), the controller's previous
    inputs, plans and network state: deep copies) and scenario, whose record starts at the present sample
    and keeps the whole rest of the run. sim itself is not changed."""
    new = copy.copy(sim)
    new.controller = copy.deepcopy(sim.controller)
    new.safety = copy.deepcopy(sim.safety)
    new.poses, new.leader = sim.poses.copy(), sim.leader.copy()
    left = max(sim.scenario.steps - sim.k, 0) + 1
    new._rec = {k: Ring(min(left, 64), True) for k in sim._rec}      # grows: small to send to a worker
    new._whole = False                 # the network's per-period log is the live run's, not a prediction's
    new._keep_network_log()
    new.wall_time = 0.0
    new._record_state()
    return new


def run_on(sim: Simulation, steps: int | None = None, progress=None) -> Result:
    """Advance sim by at most steps periods (None: to the end of its run) and return its record as a Result;
    progress(k, steps of the run) after each period, if given (it may raise to stop)."""
    n = sim.scenario.steps
    end = n if steps is None else min(n, sim.k + int(steps))
    with np.errstate(all="ignore"):
        while not sim.done and sim.k < end:
            sim.step()
            if progress is not None:
                progress(sim.k, n)
    return sim.result()
