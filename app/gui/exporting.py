"""The session's handlers of the Share tab: replay page, animation, plots as PNG / SVG, the view as PNG.

What is exported is the run so far (the live record, as "Download run (CSV)"), or before any step the
predicted run of the design. The files are made in a thread of their own (a 30 s replay takes about
0.5 s, an animation some seconds), so the page keeps playing; one export at a time per tab. The plots are
drawn again by matplotlib from the same data and series the page's uPlot charts show.
"""
from __future__ import annotations

import io
import threading
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from core import Result
from core.timeline import event_times

from ..outputs import animation, figures
from . import intents as it
from .live import HISTORY_CAP
from .panels.plots import EXPORT_POINTS, PLOTS, title_of
from .text import safe_filename
from .thinning import thin

if TYPE_CHECKING:
    from .session import Session

VIEW_TIMEOUT = 10.0      # s to wait for the page's render of the view


def handlers(s: Session) -> dict[type, Callable[[Any], Any]]:
    """The handler of each Share intent, bound to the session."""
    table: dict[type, Callable[..., Any]] = {it.ExportReplay: _replay, it.ExportAnimation: _animation,
                                             it.SavePlot: _plot, it.SaveView: _view}
    return {k: partial(fn, s) for k, fn in table.items()}


def the_run(s: Session) -> tuple[Result | None, str]:
    """The run to export and how to name it: the live record, else the predicted run (None: neither yet)."""
    res = s.live.sim.result()
    if res.steps > 0:
        return res, "the run so far"
    if s.pred_result is not None and s.pred_result.steps > 0:
        return s.pred_result, "the predicted run (press Play for the live one)"
    return None, ""


_busy: set[int] = set()
_busy_lock = threading.Lock()


def _in_thread(s: Session, what: str, make: Callable[[], tuple[str, bytes]]) -> None:
    """make() in a thread; its (file name, bytes) downloaded by the page; one export per tab at a time."""
    with _busy_lock:
        if s.client_id in _busy:
            s.notify("Still exporting", "The last export is not finished yet; try again in a moment.",
                     color="blue", seconds=4)
            return
        _busy.add(s.client_id)

    def job() -> None:
        try:
            name, data = make()
            if not s.closed:
                s.client.send_file_download(name, data, save_immediately=True)
        except Exception as e:      # noqa: BLE001 - a failed export is told, the session goes on
            s.report(what, e)
        finally:
            with _busy_lock:
                _busy.discard(s.client_id)
    threading.Thread(target=job, name=f"export-{s.client_id}", daemon=True).start()


def _replay(s: Session, _: it.ExportReplay) -> None:
    res, which = the_run(s)
    if res is None:
        s.notify("Nothing to export yet", "Press Play or Step first.", color="blue", seconds=5)
        return
    from . import replay
    name = safe_filename(s.preset.name, "-replay.html")
    s.notify("Exporting the replay", f"{which}: {name}", color="blue", seconds=4)
    _in_thread(s, "exporting the replay", lambda: (name, replay.record(res).html.encode("utf-8")))


def _animation(s: Session, i: it.ExportAnimation) -> None:
    res, which = the_run(s)
    if res is None:
        s.notify("Nothing to export yet", "Press Play or Step first.", color="blue", seconds=5)
        return
    if i.kind not in ("gif", "mp4") or not 0 < i.fps <= 60:
        s.notify("Refused", f"An animation is GIF or MP4 at 1..60 frames per second (got {i.kind}, {i.fps:g}).",
                 color="red", seconds=8)
        return
    name = safe_filename(s.preset.name, f"-run.{i.kind}")
    frames = len(animation.frame_times(res, i.fps)[0])
    s.notify(f"Rendering the animation ({i.kind.upper()})", f"{which}: {frames} frames of {i.size[0]}x{i.size[1]} "
             "pixels; the download starts when it is done.", color="blue", seconds=6)
    _in_thread(s, "rendering the animation", lambda: (name, animation.encode(i.kind, res, i.fps, i.size)))


def plot_file(x: np.ndarray, ys: list[np.ndarray], series: list[Any], title: str, fmt: str,
              log: bool = False, changes: list[float] | None = None) -> bytes:
    """One plot drawn by matplotlib: series ys (each like x (n,)) over t (s), labelled, coloured and dashed
    as the page's uPlot series say (dicts with 'label', 'stroke' as CSS 'rgb(r,g,b)', 'dash'), with grey
    vertical lines at the times the scenario changes (s); PNG or SVG."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.0, 4.2), layout="constrained")
    for k, tc in enumerate(changes or []):
        ax.axvline(tc, color="0.5", ls="-", lw=0.8, alpha=0.7, label="scenario change" if k == 0 else None)
    for y, se in zip(ys, series, strict=True):
        css = str(se.get("stroke", "rgb(0,0,0)"))
        rgb = tuple(int(c) / 255 for c in css[css.index("(") + 1:-1].split(","))
        ax.plot(x, y, color=rgb, lw=1.2, ls="--" if se.get("dash") else "-", label=str(se.get("label", "")))
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    if len(ys) <= 24:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.85)
    return figures.save_figure(fig, fmt)


def _plot(s: Session, i: it.SavePlot) -> None:
    spec = next((p for p in PLOTS if p.key == i.key), None)
    if spec is None or i.fmt not in ("png", "svg"):
        s.notify("Refused", f"No plot '{i.key}' as {i.fmt}.", color="red", seconds=6)
        return
    live = s.live
    if live.sim.k == 0 and len(live.sim.history("t")) < 2:
        s.notify("Nothing to save yet", "Press Play or Step first: the plots show the run so far.", color="blue",
                 seconds=5)
        return
    d = live.plot_data(HISTORY_CAP + 1)
    x, ys, note = spec.data(d, live.scenario)
    x, ys = thin(x, ys, EXPORT_POINTS)
    series = spec.series(live.scenario.M)
    log = s.views.panels.plots.log and spec.log_floor is not None
    if log:
        ys = [np.maximum(np.abs(y), spec.log_floor or 0.0) for y in ys]
    title = title_of(spec, "", log, note)
    data = plot_file(np.asarray(x, float), [np.asarray(y, float) for y in ys], list(series), title, i.fmt, log,
                     [tc for tc in event_times(s.scenario) if tc <= live.sim.t + 1e-9])
    s.client.send_file_download(safe_filename(f"{s.preset.name}-{spec.key}", f".{i.fmt}"), data,
                                save_immediately=True)


def view_png(rgba: np.ndarray) -> bytes:
    """A page render (H, W, 4) uint8 with a transparent background, over white, as PNG bytes."""
    from PIL import Image
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    rgb = (rgba[..., :3].astype(np.float32) * a + 255.0 * (1.0 - a)).round().astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    return buf.getvalue()


def _view(s: Session, _: it.SaveView) -> None:
    cam = s.client.camera
    W = int(cam.image_width or 1280)
    H = int(cam.image_height or 800)

    def make() -> tuple[str, bytes]:
        rgba = s.client.get_render(H, W, transport_format="png", timeout=VIEW_TIMEOUT)
        return safe_filename(s.preset.name, "-view.png"), view_png(np.asarray(rgba))
    _in_thread(s, "saving the view", make)
