"""The wide plots view (issue 23, item 10): four plots at once beside the scene, for a lecture at 1600 x 900.

A panel of its own (viser's ``add_panel``) docked at the page's left edge holds four plots stacked, each a
PlotsPanel plot without its legend (the series have the robots' colours); the main panel is docked at the
right edge, wide enough for its tabs in two rows and the run's buttons in one; the scene is drawn between
the two. Off, the panel is hidden and the main panel floats at the top right again.
"""
from __future__ import annotations

import viser

from .plots import PLOTS, PlotsPanel

GLANCE = ("e1", "e2a", "e2b", "shape")   # the paper's consensus errors and whether the shape is reached
PLOTS_WIDTH = 520        # px: the plots' panel, docked left
PANEL_WIDTH = 470        # px: the main panel, docked right (9 tabs in two rows, Play .. Reset in one row)
FLOAT_WIDTH = 400        # px: the main panel floating (viser's 'large' control width)
PLOT_HEIGHT = 160        # px: each plot's canvas; four with their titles and time axes fit 900 px
PLOT_HEIGHT_PRESENTING = 150   # px: the same with presentation mode's larger titles and tick labels


class WidePlots:
    """Handles: panel (the plots' own panel), plots (a PlotsPanel of the GLANCE plots); on: shown."""

    def __init__(self, gui: viser.GuiApi):
        self.gui = gui
        self.on = False
        self.panel = gui.add_panel(visible=False)
        tab = self.panel.add_tab("Plots at a glance, against t (s)", viser.Icon.CHART_LINE)
        self.plots = PlotsPanel(gui, None, tab, tuple(p for p in PLOTS if p.key in GLANCE))
        self.plots.legend = False
        self.plots.time_label = False          # the panel's tab says the plots are against t (s)
        self.plots.height = PLOT_HEIGHT

    def set_style(self, presenting: bool, axis_font: str | None, log: bool) -> None:
        """Presentation mode (larger tick labels: axis_font, a CSS font; None: viser's) and the log scale."""
        self.plots.axis_font = axis_font
        self.plots.height = PLOT_HEIGHT_PRESENTING if presenting else PLOT_HEIGHT
        self.plots.log = log

    def layout(self, on: bool, presenting: bool, M: int) -> None:
        """Show the four plots beside the scene (on), for M followers, or hide them; the main panel docked
        right beside them, else floating; wide enough for its tabs in two rows while presenting."""
        was, self.on = self.on, on
        self.panel.visible = on
        main = self.gui.main_panel
        if on:
            self.plots.rebuild(M)
            if not was:
                self.panel.dock_left()
                self.panel.set_width(PLOTS_WIDTH)
                main.dock_right()
        else:
            for h in self.plots.plots.values():
                h.remove()
            self.plots.plots = {}
            if was:
                main.float(x=-15, y=15)
        main.set_width(PANEL_WIDTH if on or presenting else FLOAT_WIDTH)
