"""The Plots tab: one table of plots; adding a plot is adding one PlotSpec.

Each spec says its title (and unit, shown in milli- or micro-units when the values are small), its
series for M followers and how its data come from the live run's PlotData.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

from core import Scenario
from core.timeline import event_times

from .. import intents as it
from ..live import PlotData
from ..look import color, css
from ..thinning import thin
from ..timeline_edits import vertical_lines
from .timeline import CHANGE_SCALE, EVENT_SERIES
from .wiring import Wiring

PLOT_POINTS = 200        # samples sent per plot update (thinned keeping each bucket's extremes, app.gui.thinning;
                         # a plot is a few hundred pixels wide)
EXPORT_POINTS = 1200     # samples per series in a saved plot (PNG / SVG)
Columns = tuple[np.ndarray, list[np.ndarray], str]      # x, one array per series, a note for the title
_PAIR = ("rgb(31,119,180)", "rgb(255,127,14)")
OFF_SCALE = 3.0          # a limit beyond this many times the signal's largest value is not drawn (it would
                         # flatten the signal); the title says where it is instead


def _followers(M: int) -> list[uplot.Series]:
    return [uplot.Series(label=f"R{i + 1}", stroke=css(color(i)), width=2) for i in range(M)]


def _limits(*labels: str) -> Callable[[int], list[uplot.Series]]:
    return lambda M: _followers(M) + [uplot.Series(label=lb, stroke="rgb(220,20,30)", width=1.5, dash=(6.0, 4.0))
                                      for lb in labels]


def _subsystems(M: int) -> list[uplot.Series]:
    return [uplot.Series(label=lb, stroke=c, width=2) for lb, c in zip(("heading", "lateral"), _PAIR, strict=True)]


# The time the scene shows (the time slider), drawn in every plot while it is not now: a vertical line on the
# 'changes' scale (timeline_edits.vertical_lines), the last series of every plot.
CURSOR_SERIES = uplot.Series(label="shown time", stroke="rgb(150,40,200)", width=2, scale="changes",
                             points={"show": False})
PREDICTED_STROKE, GHOST_STROKE = "rgb(31,119,180)", "rgb(160,160,160)"


def _compared(label: str) -> list[uplot.Series]:
    return [uplot.Series(label=label, stroke="rgb(30,30,30)", width=2),
            uplot.Series(label="this design, predicted", stroke=PREDICTED_STROKE, width=2),
            uplot.Series(label="ghost (kept run)", stroke=GHOST_STROKE, width=2, dash=(4.0, 3.0))]


def _other(d: PlotData, run: tuple[np.ndarray, np.ndarray, np.ndarray] | None, which: int) -> np.ndarray:
    """Another run's series (1: largest consensus error, 2: shape error) at the plot's times (NaN: none)."""
    if run is None:
        return np.full(len(d.t), np.nan)
    gt, *series = run
    return np.interp(d.t, gt, series[which - 1], left=np.nan, right=np.nan)


def _compare(d: PlotData, which: int, now: np.ndarray) -> list[np.ndarray]:
    """The live run's series, this design's predicted run and the kept run (the two only with a ghost kept:
    comparing the design now with the kept one is what the ghost is for)."""
    pred = d.predicted if d.ghost is not None else None
    return [np.asarray(now, np.float64), _other(d, pred, which), _other(d, d.ghost, which)]


def _cols(a: np.ndarray) -> list[np.ndarray]:
    return [np.ascontiguousarray(a[:, i], np.float64) for i in range(a.shape[1])]


@dataclass(frozen=True)
class PlotSpec:
    """One plot: key, title, unit (None: fixed title), its series for M followers, its data; log_floor: the
    smallest value drawn on a log scale (None: the plot has no log scale)."""
    key: str
    title: str
    unit: str | None
    series: Callable[[int], list[uplot.Series]]
    data: Callable[[PlotData, Scenario], Columns]
    log_floor: float | None = None


def _with_limits(x: np.ndarray, a: np.ndarray, lo: float, hi: float, unit: str) -> Columns:
    """The signal and its limits; a limit far beyond the signal is left out and named in the note."""
    one = np.ones(len(x))
    m = float(np.nanmax(np.abs(a), initial=0.0)) if a.size else 0.0
    shown, off = [], []
    for lim in (hi, lo):
        if m > 0 and abs(lim) > OFF_SCALE * m:
            shown.append(one * np.nan)
            off.append(f"{lim:g}")
        else:
            shown.append(one * lim)
    note = f"; limits {' / '.join(off)} {unit} off scale" if off else ""
    return x, [*_cols(a), *shown], note


def _gap_series(M: int) -> list[uplot.Series]:
    return [uplot.Series(label="closest two robots", stroke="rgb(30,30,30)", width=2),
            uplot.Series(label="contact: 2r", stroke="rgb(220,20,30)", width=1.5, dash=(6.0, 4.0)),
            uplot.Series(label="obstacle clearance", stroke="rgb(31,119,180)", width=2),
            uplot.Series(label="touch: 0", stroke="rgb(31,119,180)", width=1.5, dash=(3.0, 3.0))]


def _gaps(d: PlotData, sc: Scenario) -> Columns:
    """The smallest centre distance of two robots and the smallest obstacle clearance, with where each
    becomes a contact (2 r and 0; none without bodies or obstacles)."""
    n = len(d.t)
    pair = np.full(n, np.nan) if d.pair_distance is None else np.asarray(d.pair_distance, np.float64)
    clear = np.full(n, np.nan) if d.clearance is None else np.asarray(d.clearance, np.float64)
    clear = np.where(np.isfinite(clear), clear, np.nan)
    spec = sc.safety
    two_r = np.full(n, np.nan if spec is None else 2 * spec.radius)
    zero = np.full(n, np.nan if spec is None or not len(spec.radii) else 0.0)
    note = "" if spec is not None else "; no bodies set (Parameters, Bodies)"
    return d.t, [pair, two_r, clear, zero], note


PLOTS: tuple[PlotSpec, ...] = (
    PlotSpec("e1", "e1: heading consensus error", "rad", _followers, lambda d, sc: (d.t, _cols(d.e1), ""), 1e-9),
    PlotSpec("e2a", "e2, z2 component", "m", _followers, lambda d, sc: (d.t, _cols(d.e2[:, :, 0]), ""), 1e-9),
    PlotSpec("e2b", "e2, z3 component", "m", _followers, lambda d, sc: (d.t, _cols(d.e2[:, :, 1]), ""), 1e-9),
    PlotSpec("v", "v (m/s) with limits", None, _limits("v_max", "v_min"),
             lambda d, sc: _with_limits(d.tv, d.v, sc.v_min, sc.v_max, "m/s")),
    PlotSpec("w", "omega (rad/s) with limits", None, _limits("+omega_max", "-omega_max"),
             lambda d, sc: _with_limits(d.tv, d.omega, -sc.omega_max, sc.omega_max, "rad/s")),
    PlotSpec("largest", "Largest consensus error", None, lambda M: _compared("now"),
             lambda d, sc: (d.t, _compare(d, 1, d.largest), ""), 1e-9),
    PlotSpec("shape", "Shape error", "m", lambda M: _compared("shape"),
             lambda d, sc: (d.t, _compare(d, 2, d.shape), ""), 1e-9),
    PlotSpec("iters", "GPNN iterations per step", None, _subsystems, lambda d, sc: (d.tv, _cols(d.iterations), ""),
             0.5),
    PlotSpec("rounds", "Exchange rounds per step", None, _subsystems, lambda d, sc: (d.tv, _cols(d.rounds), "")),
    PlotSpec("gaps", "Smallest gaps", "m", _gap_series, _gaps),
)


def scaled(values: list[np.ndarray]) -> tuple[float, str]:
    """uPlot prints at most 3 decimals: (factor, prefix) showing small values in milli- or micro-units."""
    fin = np.concatenate([np.abs(v[np.isfinite(v)]) for v in values]) if values else np.zeros(0)
    m = float(fin.max()) if fin.size else 0.0
    if m >= 0.05 or m == 0:
        return 1.0, ""
    return (1e3, "m") if m >= 5e-5 else (1e6, "µ")


def title_of(spec: PlotSpec, prefix: str, log: bool = False, note: str = "") -> str:
    """A plot's title with its unit and prefix, '|.|, log scale' on a log scale, and a note."""
    t = spec.title if spec.unit is None else f"{spec.title} ({prefix}{spec.unit})"
    return t + (", |·| on a log scale" if log else "") + note


class PlotsPanel:
    """Handles: log (checkbox), plots[key], one uPlot per PlotSpec of specs; log: whether the errors and
    iterations are drawn on a log scale; aspect: width / height of each plot; height: each plot's height, px
    (None: from aspect); legend: whether each plot has its legend; changes: whether each plot has a last
    series of vertical lines at the design's change times (only a design with a timeline has one)."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring | None, container: Any,
                 specs: tuple[PlotSpec, ...] = PLOTS):
        """container: the tab the plots live in (plots re-made later are put back there); wiring None: no
        'Log scale' box (another panel's box decides); specs: the plots, the first with one series per
        follower."""
        self.gui = gui
        self.container = container
        self.specs = specs
        self.log = False
        self.aspect = 1.6
        self.height: int | None = None
        self.legend = True
        self.time_label = True                 # the time axis labelled 't (s)' (False: more height for the curve)
        self.axis_font: str | None = None      # presentation mode: larger tick labels (drawn on the canvas)
        if wiring is not None:
            self.log_box = gui.add_checkbox("Log scale", False, hint="Errors (as |e|), the shape error and the "
                                            "GPNN iterations on a logarithmic scale: small errors and the first "
                                            "seconds both readable")
            wiring.on_update(self.log_box, lambda ev: it.SetLogScale(bool(ev.target.value)))
        self.plots: dict[str, viser.GuiUplotHandle] = {}
        self.changes = False                   # the plots carry a series of vertical lines at the change times
        self._empty: dict[str, frozenset[int]] = {}     # per plot: its series hidden for want of a finite value

    def set_log(self, on: bool, M: int) -> None:
        """Draw the log-capable plots on a log scale (on) or a linear one; rebuilds the plots."""
        self.log = on
        self.rebuild(M)

    def rebuild(self, M: int) -> None:
        """New plots with series for M followers."""
        for h in self.plots.values():
            h.remove()
        self.M = M
        self.plots = {spec.key: self._make(spec, title_of(spec, "", self.log and spec.log_floor is not None), None,
                                           None) for spec in self.specs}

    def _make(self, spec: PlotSpec, title: str, data: tuple[np.ndarray, ...] | None,
              order: float | None, empty: frozenset[int] = frozenset()) -> viser.GuiUplotHandle:
        """A plot; empty: the spec's series with no finite value, hidden (uPlot 1.6 draws nothing of a chart
        with a shown all-NaN series: the compared plots without a ghost, a limit off scale)."""
        self._empty[spec.key] = empty
        log = self.log and spec.log_floor is not None
        scales = {"x": uplot.Scale(time=False, auto=True), **CHANGE_SCALE}
        if log:
            scales["y"] = uplot.Scale(distr=3, log=10, auto=True)
        # the change times, then the shown time, last
        own = [uplot.Series(**{**ser, "show": False}) if i in empty else ser
               for i, ser in enumerate(spec.series(self.M))]
        series = [*own, *([EVENT_SERIES] if self.changes else []), CURSOR_SERIES]
        if data is None:
            data = (np.array([0.0, 1.0]), *(np.full(2, np.nan) for _ in series))
        with self.container:
            font = {} if self.axis_font is None else {"font": self.axis_font, "labelFont": "bold " + self.axis_font}
            t_axis = uplot.Axis(label="t (s)", **font) if self.time_label else uplot.Axis(**font)  # type: ignore[typeddict-item]
            axes = (t_axis, uplot.Axis(size=72 if font else 64, **font))  # type: ignore[typeddict-item]
            return self.gui.add_uplot(data, (uplot.Series(label="t (s)"), *series), title=title, scales=scales,
                                      axes=axes, aspect=self.aspect, height=self.height, order=order,
                                      legend=None if self.legend else {"show": False})

    def show(self, d: PlotData, sc: Scenario, cursor: float | None = None) -> None:
        """Every plot from the run's data, each thinned to PLOT_POINTS keeping its extremes, with a vertical
        line at cursor (s: the time the scene shows; None: now, no line). Nothing while the plots are for
        another robot count."""
        if (sc.timeline is not None) != self.changes and d.e1.shape[1] == sc.M == self.M:
            self.changes = sc.timeline is not None      # a series for the change times only with a timeline
            self.rebuild(sc.M)
        first = self.plots[self.specs[0].key]
        if not len(d.t) or d.e1.shape[1] != sc.M or len(first.data) != sc.M + 2 + self.changes:
            return
        changes = event_times(sc)
        for spec in self.specs:
            x, ys, note = spec.data(d, sc)
            x, ys = thin(x, ys, PLOT_POINTS)
            log = self.log and spec.log_floor is not None
            pre = ""
            if log:
                floor = spec.log_floor or 0.0
                ys = [np.maximum(np.abs(y), floor) for y in ys]
            elif spec.unit is not None:
                f, pre = scaled(ys)
                ys = [y * f for y in ys]
            title = title_of(spec, pre, log, note)
            empty = frozenset(i for i, y in enumerate(ys) if not np.isfinite(y).any())
            h = self.plots[spec.key]
            if self.changes:
                x, ys = vertical_lines(x, ys, changes)
            x, ys = vertical_lines(x, ys, [] if cursor is None else [cursor])
            data = tuple(np.asarray(a, np.float32) for a in (x, *ys))    # float32: half the bytes, ample for a plot
            if h.title != title or empty != self._empty.get(spec.key):
                # a new title (units now in mrad, say) re-creates the page's chart, and the re-created chart
                # kept the old chart's time range (an 8.8 s run drawn on 0..100 s): make the plot anew instead
                order = h.order
                h.remove()
                self.plots[spec.key] = self._make(spec, title, data, order, empty)
            else:
                h.data = data  # type: ignore[assignment]
