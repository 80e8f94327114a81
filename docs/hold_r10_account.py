"""The paper's hold R = 10 case, GPNN against DAQP step by step (README, 'The hold, R = 10 case').

    .venv/bin/python docs/hold_r10_account.py

Prints each solver's deviations from the QPs as posed (core.metrics.deviations), the first steps with a
widened bound, the largest position gap at chosen steps (GPNN at tolerance 1e-10 and 1e-12 against
DAQP, compiled against numpy GPNN) and the first step at which the widened rows differ.
"""
from pathlib import Path

import numpy as np

import core
from core import metrics
from core.controller import Controller

hold = core.load_preset(Path(__file__).resolve().parents[1] / "presets" / "paper-hold.json")
runs = {}
for name, sc, backend in (("gpnn numba", hold, "numba"), ("gpnn numpy", hold, "numpy"),
                          ("daqp", hold.with_preset_changes(solver={"method": "exact"}), "numpy"),
                          ("gpnn tol 1e-12", hold.with_preset_changes(solver={"tol": 1e-12}), "numba")):
    sim = core.Simulation(sc)
    sim.controller = Controller(sc, backend=backend)
    runs[name] = r = sim.run()
    print(f"{name:15s} {metrics.deviations(r)}  max|v| {np.abs(r.v).max():.3g} m/s  largest residual "
          f"{np.nanmax(r.residual):.2g}  first widened steps {np.flatnonzero(r.relaxed.any(axis=1))[:3].tolist()}")
x = runs["daqp"]
print("step  gpnn-daqp  gpnn(1e-12)-daqp  numba-numpy   (largest position gap, m)")
for k in (1, 10, 30, 45, 60, 70, 80, 100, 120, 150, 200, 300):
    gap = [np.abs(runs[a].poses[k] - runs[b].poses[k]).max()
           for a, b in (("gpnn numba", "daqp"), ("gpnn tol 1e-12", "daqp"), ("gpnn numba", "gpnn numpy"))]
    print(f"{k:4d}  {gap[0]:9.2g}  {gap[1]:16.2g}  {gap[2]:11.2g}")
same = (runs["gpnn numba"].relaxed_rows == x.relaxed_rows).all(axis=1)
print("first step whose widened rows differ, GPNN against DAQP:", int(np.flatnonzero(~same)[0]))
