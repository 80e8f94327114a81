"""A sweep's table: the rows as a pandas DataFrame, the plot's points (mean and 95 % interval over the
samples) and the plot itself."""
from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from .runs import _vary_column


def to_frame(rows: Iterable[dict], columns: list[str] | None = None):
    """The rows as a pandas DataFrame, columns in the plan's order (any others after them)."""
    import pandas as pd
    rows = list(rows)
    df = pd.DataFrame(rows)
    if columns:
        order = [c for c in columns if c in df.columns] + [c for c in df.columns if c not in columns]
        df = df.reindex(columns=order)
    return df


Z95 = 1.959963984540054     # the standard normal's 97.5 % quantile
NULL = "null"               # a varied value of null in the plot's table (its JSON spelling)


def plot_table(df, plot: dict, paths: list[str] | None = None):
    """The points of a plot request: one row per line and x with y's mean, its 95 % interval and n.

    A line is one combination of the varied values other than x (``paths``: the vary paths; default
    x and color), so that nothing varied is averaged over except the samples. y's finite values over
    the samples of a point are averaged (booleans as 0/1: the fraction); the interval is Student's t
    for a mean (n > 1) and Wilson's score interval for a fraction, so that "all 20 converged" is not
    reported as certain. With one sample lo = hi = the value. Columns: line (e.g. 'coordination.scheme =
    hold, duration = 30'), color (the color path's value, or None), x, mean, lo, hi, n (finite values),
    runs (rows).
    """
    import pandas as pd
    from scipy import stats

    x, y, color = plot["x"], plot["y"], plot.get("color")
    paths = list(paths) if paths is not None else [p for p in (color, x) if p]
    others = ([color] if color else []) + [_vary_column(p) for p in paths if p not in (x, color)]
    out = []
    keys = [*others, x]
    # a varied value of null (an optional field left empty, e.g. network.range) is a line and a point of its
    # own, named as the spec wrote it; grouping on a missing value would drop or mislabel it
    df = df.assign(**{k: df[k].astype(object).where(df[k].notna(), NULL) for k in keys if k in df})
    for key, g in df.groupby(keys, sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        col = g[y] if y in g else pd.Series([], dtype=float)
        is_bool = col.dropna().map(lambda v: isinstance(v, (bool, np.bool_))).all() and col.notna().any()
        vals = pd.to_numeric(col, errors="coerce").astype(float).to_numpy()
        vals = vals[np.isfinite(vals)]
        n = len(vals)
        mean = float(vals.mean()) if n else math.nan
        lo = hi = mean
        if n > 1 and is_bool:
            p, z = mean, Z95
            c = (p + z * z / (2 * n)) / (1 + z * z / n)
            h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
            lo, hi = c - h, c + h
        elif n > 1:
            h = float(stats.t.ppf(0.975, n - 1) * vals.std(ddof=1) / math.sqrt(n))
            lo, hi = mean - h, mean + h
        line = ", ".join(f"{k} = {v}" for k, v in zip(others, key[:-1], strict=True))
        out.append({"line": line, "color": key[0] if color else None, "x": key[-1], "mean": mean, "lo": lo,
                    "hi": hi, "n": n, "runs": len(g)})
    return pd.DataFrame(out, columns=["line", "color", "x", "mean", "lo", "hi", "n", "runs"])
