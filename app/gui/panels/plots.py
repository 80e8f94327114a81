"""The Plots tab: one table of plots; adding a plot is adding one PlotSpec.

Each spec says its title (and unit, shown in milli- or micro-units when the values are small), its
series for M followers and how its data come from the live run's PlotData.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot as uplot

from core import Scenario

from ..live import PlotData
from ..look import color, css

PLOT_POINTS = 600        # samples sent per plot update (decimated)
Columns = tuple[np.ndarray, list[np.ndarray]]      # x, then one array per series
_PAIR = ("rgb(31,119,180)", "rgb(255,127,14)")


def _followers(M: int) -> list[uplot.Series]:
    return [uplot.Series(label=f"R{i + 1}", stroke=css(color(i)), width=2) for i in range(M)]


def _limits(*labels: str) -> Callable[[int], list[uplot.Series]]:
    return lambda M: _followers(M) + [uplot.Series(label=lb, stroke="rgb(220,20,30)", width=1.5, dash=(6.0, 4.0))
                                      for lb in labels]


def _subsystems(M: int) -> list[uplot.Series]:
    return [uplot.Series(label=lb, stroke=c, width=2) for lb, c in zip(("heading", "lateral"), _PAIR, strict=True)]


def _cols(a: np.ndarray) -> list[np.ndarray]:
    return [np.ascontiguousarray(a[:, i], np.float64) for i in range(a.shape[1])]


@dataclass(frozen=True)
class PlotSpec:
    """One plot: key, title, unit (None: fixed title), its series for M followers, its data."""
    key: str
    title: str
    unit: str | None                                  # None: the title is fixed
    series: Callable[[int], list[uplot.Series]]
    data: Callable[[PlotData, Scenario], Columns]


def _with_limits(x: np.ndarray, a: np.ndarray, lo: float, hi: float) -> Columns:
    one = np.ones(len(x))
    return x, [*_cols(a), one * hi, one * lo]


PLOTS: tuple[PlotSpec, ...] = (
    PlotSpec("e1", "e1: heading consensus error", "rad", _followers, lambda d, sc: (d.t, _cols(d.e1))),
    PlotSpec("e2a", "e2, z2 component", "m", _followers, lambda d, sc: (d.t, _cols(d.e2[:, :, 0]))),
    PlotSpec("e2b", "e2, z3 component", "m", _followers, lambda d, sc: (d.t, _cols(d.e2[:, :, 1]))),
    PlotSpec("v", "v (m/s) with limits", None, _limits("v_max", "v_min"),
             lambda d, sc: _with_limits(d.tv, d.v, sc.v_min, sc.v_max)),
    PlotSpec("w", "omega (rad/s) with limits", None, _limits("+omega_max", "-omega_max"),
             lambda d, sc: _with_limits(d.tv, d.omega, -sc.omega_max, sc.omega_max)),
    PlotSpec("shape", "Shape error", "m",
             lambda M: [uplot.Series(label="shape", stroke="rgb(30,30,30)", width=2)],
             lambda d, sc: (d.t, [np.asarray(d.shape, np.float64)])),
    PlotSpec("iters", "GPNN iterations per step", None, _subsystems, lambda d, sc: (d.tv, _cols(d.iterations))),
    PlotSpec("rounds", "Exchange rounds per step", None, _subsystems, lambda d, sc: (d.tv, _cols(d.rounds))),
)


def scaled(values: list[np.ndarray]) -> tuple[float, str]:
    """uPlot prints at most 3 decimals: (factor, prefix) showing small values in milli- or micro-units."""
    fin = np.concatenate([np.abs(v[np.isfinite(v)]) for v in values]) if values else np.zeros(0)
    m = float(fin.max()) if fin.size else 0.0
    if m >= 0.05 or m == 0:
        return 1.0, ""
    return (1e3, "m") if m >= 5e-5 else (1e6, "µ")


def title_of(spec: PlotSpec, prefix: str) -> str:
    """A plot's title with its unit and prefix."""
    return spec.title if spec.unit is None else f"{spec.title} ({prefix}{spec.unit})"


class PlotsPanel:
    """Handles: plots[key], one uPlot per PlotSpec."""

    def __init__(self, gui: viser.GuiApi):
        self.gui = gui
        self.plots: dict[str, viser.GuiUplotHandle] = {}

    def rebuild(self, M: int) -> None:
        """New plots with series for M followers."""
        for h in self.plots.values():
            h.remove()
        self.plots = {}
        x_scale = {"x": uplot.Scale(time=False, auto=True)}
        for spec in PLOTS:
            series = spec.series(M)
            data = tuple(np.zeros(1, np.float64) for _ in range(len(series) + 1))
            self.plots[spec.key] = self.gui.add_uplot(
                data, (uplot.Series(label="t (s)"), *series), title=title_of(spec, ""), scales=x_scale,
                axes=(uplot.Axis(label="t (s)"), uplot.Axis(size=64)), aspect=1.6)

    def show(self, d: PlotData, sc: Scenario) -> None:
        """Every plot from the run's data (nothing while the plots are for another robot count)."""
        if not len(d.t) or d.e1.shape[1] != sc.M or len(self.plots["e1"].data) != sc.M + 1:
            return
        for spec in PLOTS:
            x, ys = spec.data(d, sc)
            if spec.unit is not None:
                f, pre = scaled(ys)
                ys = [y * f for y in ys]
                title = title_of(spec, pre)
                if self.plots[spec.key].title != title:
                    self.plots[spec.key].title = title
            self.plots[spec.key].data = (np.asarray(x, np.float64), *ys)
