"""What the page is sent is what the run says (issue 23), without a browser: thinning that keeps the peaks,
the stability chart's columns and words, a bound printed as it is written."""
from __future__ import annotations

import json

import numpy as np
import pytest

from app.gui.thinning import extrema_indices, thin


def test_thinning_keeps_every_buckets_extremes():
    rng = np.random.default_rng(3)
    n, cap = 3001, 200
    Y = np.cumsum(rng.normal(size=(n, 4)), axis=0)
    Y[1, 2] = -1e3                                   # a one-sample spike (e1's at t = 0.1 s)
    Y[1777, 0] = 1e3
    idx = extrema_indices([Y[:, :2], Y[:, 2], Y[:, 3]], cap)
    assert np.all(np.diff(idx) > 0) and idx[0] == 0 and idx[-1] == n - 1
    assert 1 in idx and 1777 in idx
    nb = cap // 2
    b = -(-n // nb)
    assert len(idx) <= 2 * 4 * nb + 2
    for k in range(nb):                               # brute force: each bucket's min and max of each column
        lo, hi = k * b, min((k + 1) * b, n)
        if lo >= n:                                   # the last buckets of the padded length are empty
            continue
        for j in range(4):
            seg = Y[lo:hi, j]
            assert Y[idx[(idx >= lo) & (idx < hi)], j].min() == seg.min()
            assert Y[idx[(idx >= lo) & (idx < hi)], j].max() == seg.max()


def test_thinning_leaves_short_series_and_ignores_nan():
    x = np.arange(150.0)
    y = np.sin(x)
    assert thin(x, [y], 200)[0] is x
    Y = np.full(1000, np.nan)
    Y[500] = 4.0
    idx = extrema_indices([Y], 100)
    assert 500 in idx and len(idx) <= 102
    xs, (ys,) = thin(np.arange(1000.0), [Y], 100)
    assert np.nanmax(ys) == 4.0 and len(xs) == len(ys)


def test_smooth_series_thin_to_about_the_cap():
    t = np.linspace(0, 30, 3001)
    cols = [np.exp(-t)[:, None] * np.arange(1, 6)]
    assert len(extrema_indices(cols, 200)) <= 202


def test_stability_columns_are_finite_with_this_designs_line():
    from app.gui.panels.analysis import stability_columns
    from app.gui.timeline_edits import HIGH, LOW
    R_values = np.logspace(0, 5, 41)
    radii = 0.8 + 0.3 * np.linspace(0, 1, 41)
    radii[[0, 17]] = np.nan                           # not computed there: left out, not sent as NaN
    x, (rho, one, line) = stability_columns(R_values, radii, 250.0, exact=0.9876)
    assert all(np.isfinite(c).all() for c in (x, rho, one, line))
    assert np.all(np.diff(x) >= 0) and x[0] == R_values[1] and np.all(one == 1)
    at = np.flatnonzero(np.isclose(x, 250.0, rtol=1e-12))
    assert len(at) == 2 and set(line[at]) == {LOW, HIGH} and np.all(rho[at] == 0.9876)
    assert set(line) == {LOW, HIGH}
    assert stability_columns(R_values, np.full(41, np.nan), 10.0) is None


def test_stability_note_words():
    from app.gui.panels.analysis import stability_note
    R_values = np.logspace(0, 5, 41)
    below = stability_note(R_values, np.full(41, 0.9), 10.0, 0.919, "exchange", np.array([0.95, 0.919]), 2)
    assert "stays below 1 for every R from 1 to 1e5" in below and "nowhere" not in below
    assert "spectral radius 0.919." in below and "N_u = 2: 0.919 (this design)" in below
    assert "nearest" not in below                     # the design's own radius, one number
    above = stability_note(R_values, np.full(41, 1.2), 10.0, 1.2, "hold", None, 2)
    assert "stays above 1 for every R from 1 to 1e5" in above
    r = np.linspace(1.5, 0.45, 41)                    # crosses 1 at k = 0.5 / 0.02625 of 40 steps in log R
    cross = stability_note(R_values, r, 10.0, None, "hold", None, 2)
    assert f"crosses 1 at R ≈ {10 ** (5 * (0.5 / 0.02625) / 40):.3g}" in cross and "≈" in cross.split("This design")[1]


@pytest.mark.parametrize(("value", "words"), [(0.0, "greater than or equal to 1e-9"),
                                              (1e13, "less than or equal to 1e12")])
def test_a_bound_is_printed_as_written(value, words):
    from conftest import PAPER

    import core
    from core import PresetError
    d = json.loads(PAPER.read_text())
    d["mpc"]["Q"] = value
    with pytest.raises(PresetError) as e:
        core.parse_preset(json.dumps(d))
    text = "\n".join(e.value.errors)
    assert f"mpc.Q: Input should be {words}" in text, text
    assert "0.000000001" not in text and "1000000000000" not in text
