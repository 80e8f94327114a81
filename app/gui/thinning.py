"""Thinning a plot's columns for drawing without losing its peaks (no viser here).

A plot is a few hundred pixels wide, so a long record is sent thinned. Taking every k-th sample drew a
one-sample spike through its neighbours (e1's -0.847 mrad at t = 0.1 s on the paper's run was drawn as
-0.48 mrad); here the record is cut into buckets and each bucket keeps, for every column, the samples of
its smallest and largest value, so every drawn extreme is a recorded one.
"""
from __future__ import annotations

import numpy as np


def extrema_indices(columns: list[np.ndarray], cap: int) -> np.ndarray:
    """Increasing indices into the columns' common length n: all of them when n <= cap, else the first and
    last sample and, in each of cap // 2 buckets, the samples where any column takes its smallest and largest
    value (NaN ignored). columns: arrays (n,) or (n, k); at most 2 x (columns) indices per bucket, about 2
    when the columns are smooth."""
    if not columns:
        return np.zeros(0, int)
    Y = np.column_stack([np.asarray(c, np.float64).reshape(len(c), -1) for c in columns])
    n = len(Y)
    if n <= cap:
        return np.arange(n)
    nb = max(1, cap // 2)
    b = -(-n // nb)                                   # samples per bucket (the last one may be shorter)
    pad = nb * b - n
    Yp = np.concatenate([Y, np.repeat(Y[-1:], pad, axis=0)]) if pad else Y
    Yp = Yp.reshape(nb, b, -1)
    nan = np.isnan(Yp)
    lo = np.argmin(np.where(nan, np.inf, Yp), axis=1)     # (nb, k): an all-NaN bucket gives its first sample
    hi = np.argmax(np.where(nan, -np.inf, Yp), axis=1)
    base = (np.arange(nb) * b)[:, None]
    idx = np.concatenate([(base + lo).ravel(), (base + hi).ravel(), [0, n - 1]])
    return np.unique(np.minimum(idx, n - 1))


def thin(x: np.ndarray, ys: list[np.ndarray], cap: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """x (n,) and the series ys (each (n,)) at extrema_indices(ys, cap)."""
    if len(x) <= cap:
        return x, ys
    idx = extrema_indices(ys, cap) if ys else np.unique(np.linspace(0, len(x) - 1, cap).round().astype(int))
    return np.asarray(x)[idx], [np.asarray(y)[idx] for y in ys]
