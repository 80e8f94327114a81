"""The Share tab: the run as a replay page or an animation, each plot as PNG or SVG, the view as PNG."""
from __future__ import annotations

from typing import Literal

import viser

from .. import intents as it
from .plots import PLOTS
from .wiring import Wiring

SIZES = ("640x480", "800x600", "1280x720", "1920x1080")
DEFAULT_SIZE = "800x600"


def size_of(text: str) -> tuple[int, int]:
    """'WxH' of SIZES -> (W, H)."""
    w, h = text.split("x")
    return int(w), int(h)


class SharePanel:
    """Handles: replay, gif, mp4 (buttons), fps (number), size (dropdown), plot (dropdown of plot titles),
    plot_png, plot_svg, view_png (buttons)."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring):
        gui.add_markdown("The run so far (or, before any step, the predicted run) as a file to share.")
        self.replay = gui.add_button("Export replay (HTML)", icon=viser.Icon.WORLD_DOWNLOAD,
                                     hint="One page that plays the run in any browser, offline: play / pause, "
                                          "speed and a time slider, the preset's name and key figures")
        wiring.on_click(self.replay, lambda ev: it.ExportReplay())
        self.fps = gui.add_number("Frames per second", 10.0, min=1.0, max=30.0, step=1.0,
                                  hint="Animation frames per simulated second (played at 1x)")
        self.size = gui.add_dropdown("Animation size", SIZES, initial_value=DEFAULT_SIZE)
        self.gif = gui.add_button("Animation (GIF)", icon=viser.Icon.GIF)
        self.mp4 = gui.add_button("Animation (MP4)", icon=viser.Icon.MOVIE)
        wiring.on_click(self.gif, lambda ev: self._animation("gif"))
        wiring.on_click(self.mp4, lambda ev: self._animation("mp4"))
        titles = tuple(spec.title for spec in PLOTS)
        self._key_of = {spec.title: spec.key for spec in PLOTS}
        self.plot = gui.add_dropdown("Plot", titles, initial_value=titles[0])
        self.plot_png = gui.add_button("Save plot (PNG)", icon=viser.Icon.PHOTO)
        self.plot_svg = gui.add_button("Save plot (SVG)", icon=viser.Icon.VECTOR)
        wiring.on_click(self.plot_png, lambda ev: it.SavePlot(self._key_of[self.plot.value], "png"))
        wiring.on_click(self.plot_svg, lambda ev: it.SavePlot(self._key_of[self.plot.value], "svg"))
        self.view_png = gui.add_button("Save the view (PNG)", icon=viser.Icon.CAMERA,
                                       hint="The scene as this page shows it now")
        wiring.on_click(self.view_png, lambda ev: it.SaveView())

    def _animation(self, kind: Literal["gif", "mp4"]) -> it.ExportAnimation:
        return it.ExportAnimation(kind, float(self.fps.value), size_of(self.size.value))
