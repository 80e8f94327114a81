"""The wide plots view and the plots' empty series, on the session's own handles (no browser; the page's
boxes and pixels are tests/test_browser_layout.py's)."""
from __future__ import annotations

import numpy as np
from test_gui_session import _wait, paper_preset, session  # noqa: F401  (fixtures)

from app.gui import intents as it
from app.gui.panels.glance import GLANCE


def test_wide_view_draws_four_plots_of_the_live_record_and_goes_away(session):  # noqa: F811
    s = session
    wide = s.views.panels.wide
    assert not wide.on and not wide.panel.visible and not wide.plots.plots
    s.post(it.SetWidePlots(True))
    for _ in range(12):
        s.post(it.Step())
    s.wait_idle()
    assert wide.on and wide.panel.visible and tuple(wide.plots.plots) == GLANCE
    main = s.views.panels.plots.plots
    _wait(lambda: s.wait_idle() and all(len(wide.plots.plots[k].data[0]) == 13 == len(main[k].data[0]) for k in GLANCE),
          10)
    for key in GLANCE:       # the same data as the Plots tab's plot of the same key
        a, b = wide.plots.plots[key].data, main[key].data
        assert len(a) == len(b) and all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b, strict=True))
        assert wide.plots.plots[key].legend == {"show": False}
    s.post(it.SetWidePlots(False))
    s.wait_idle()
    assert not wide.on and not wide.panel.visible and not wide.plots.plots


def test_a_series_without_any_finite_value_is_hidden(session):  # noqa: F811
    """uPlot 1.6 drew nothing of a chart with a shown all-NaN series: without a ghost, the compared plots'
    'predicted' and 'ghost' series are all NaN; they are hidden, the live one is shown."""
    s = session
    for _ in range(5):
        s.post(it.Step())
    s.wait_idle()
    h = s.views.panels.plots.plots["largest"]
    _wait(lambda: len(s.views.panels.plots.plots["largest"].data[0]) == 6, 10)
    h = s.views.panels.plots.plots["largest"]
    shown = [ser.get("show", True) for ser in h.series[1:4]]
    assert shown == [True, False, False], shown
    assert np.isfinite(np.asarray(h.data[1], float)).all() and np.isnan(np.asarray(h.data[2], float)).all()
    e1 = s.views.panels.plots.plots["e1"]
    assert all(ser.get("show", True) for ser in e1.series)
