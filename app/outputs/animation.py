"""A run as an animation (GIF or MP4): the top-down scene as the designer draws it, with a time stamp.

The picture follows the formation (``framing.follow``: the leader, the slots and the followers around it, as
the designer's default Follow-leader view shows them), the grid moving under it and the scale bar fixed.
Frames are drawn with matplotlib (Agg) in the designer's look (``app.gui.look``: colours, the arrowhead
bodies, slot rings around the leader, edge arrows j -> i coloured by the sender, trails) and written with
imageio: GIF through Pillow, MP4 (H.264, yuv420p) through imageio-ffmpeg, whose wheel ships its own ffmpeg
binary (no system ffmpeg). Frame f shows the run at t = f / fps s of simulated time (1x speed), i.e. the
record's sample nearest that time; ``frame_times`` says which.

Everything here is batched over robots: one PolyCollection of bodies, one of slots, one LineCollection of
trails and one of edges per frame.
"""
from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402

from app.gui.look import ARROW_V, LABELS_UP_TO, LEADER_COLOR, PALETTE, body_size, edge_arrows  # noqa: E402
from core.simulate import Result  # noqa: E402

from . import framing  # noqa: E402

DEFAULT_FPS = 10.0
DEFAULT_SIZE = (800, 600)
MAX_FRAMES = 20_000
LABEL_PT = 11          # names and the scale bar's length: 11 pt at 100 dpi is 15 px, readable at the default size
_OUTLINE = ARROW_V[:4, :2].astype(float)     # the body's arrowhead in the plane, unit length, pointing +x
_RING = np.c_[np.cos(np.linspace(0, 2 * np.pi, 33)), np.sin(np.linspace(0, 2 * np.pi, 33))] * 0.5


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' pixels -> (W, H); both even (H.264 needs it) and 64..3840. Raises ValueError with the reason."""
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise ValueError(f"'{text}' is not a size WIDTHxHEIGHT in pixels, e.g. 800x600") from None
    for n, what in ((w, "width"), (h, "height")):
        if not 64 <= n <= 3840:
            raise ValueError(f"'{text}': the {what} must be 64..3840 pixels")
        if n % 2:
            raise ValueError(f"'{text}': the {what} must be even (an MP4's H.264 frames need even sizes)")
    return w, h


def frame_times(result: Result, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """(times (F,) s, the record's sample index shown at each (F,)): F = floor(duration * fps) + 1 frames."""
    t = result.t
    span = float(t[-1] - t[0]) if len(t) else 0.0
    n = int(math.floor(span * fps + 1e-9)) + 1
    times = t[0] + np.arange(n) / fps
    idx = np.clip(np.searchsorted(t, times - 1e-9), 0, len(t) - 1)
    # the nearer of the two neighbouring samples
    prev = np.clip(idx - 1, 0, len(t) - 1)
    idx = np.where(np.abs(t[prev] - times) < np.abs(t[idx] - times), prev, idx)
    return times, idx


def _rgb(c) -> tuple[float, float, float]:
    return c[0] / 255.0, c[1] / 255.0, c[2] / 255.0


def _bodies(xy: np.ndarray, theta: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Arrowhead polygons (R, 4, 2) m at xy (R, 2) heading theta (R,) of length size (R,)."""
    c, s = np.cos(theta), np.sin(theta)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)       # (R, 2, 2)
    return xy[:, None, :] + np.einsum("rij,kj->rki", rot, _OUTLINE) * size[:, None, None]


def _heads(pts: np.ndarray, size: float) -> np.ndarray:
    """Triangular heads (E, 3, 2) at the ends of the edge arrows pts (E, 2, 3)."""
    a, b = pts[:, 0, :2].astype(float), pts[:, 1, :2].astype(float)
    d = b - a
    n = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
    u = d / n
    perp = np.c_[-u[:, 1], u[:, 0]]
    hl = np.minimum(0.3 * size, 0.5 * n)
    base = b - u * hl
    return np.stack([b, base + perp * 0.13 * size, base - perp * 0.13 * size], axis=1)


class _Scene:
    """The figure and its artists; draw(k, t) updates them to sample k and returns the RGB frame."""

    def __init__(self, result: Result, size_px: tuple[int, int], title: str):
        sc = result.scenario
        self.r = result
        self.M = M = sc.M
        self.A, self.B = sc.A, sc.B
        self.offsets = sc.offsets
        self.s = s = body_size(sc.preset)
        W, H = size_px
        dpi = 100
        self.fig = fig = plt.figure(figsize=(W / dpi, H / dpi), dpi=dpi)
        self.ax = ax = fig.add_axes((0, 0, 1, 1))
        ax.set_aspect("equal")
        ax.set_axis_off()
        self.view = framing.follow(result.poses, result.leader, sc.offsets, s, (W, H))   # the formation followed
        self._grid(ax)
        self._centre = self.view.center(result.leader[0, :2])
        cols = [_rgb(PALETTE[i % len(PALETTE)]) for i in range(M)] + [_rgb(LEADER_COLOR)]
        self.cols = np.array(cols)
        self.trails = LineCollection([], colors=cols, linewidths=1.6, alpha=0.85, zorder=2)
        ax.add_collection(self.trails)
        self.slots = PolyCollection([], closed=True, facecolors="none", edgecolors=cols[:M], linewidths=1.2,
                                    alpha=0.75, zorder=3)
        ax.add_collection(self.slots)
        self.edges = LineCollection([], linewidths=0.9, alpha=0.8, zorder=4)
        self.heads = PolyCollection([], closed=True, alpha=0.8, linewidths=0, zorder=4)
        ax.add_collection(self.edges)
        ax.add_collection(self.heads)
        self.sizes = np.r_[np.full(M, s), 1.15 * s]
        self.bodies = PolyCollection([], closed=True, facecolors=cols, edgecolors="0.15", linewidths=0.4,
                                     zorder=5)
        ax.add_collection(self.bodies)
        names = [f"R{i + 1}" for i in range(M)] + ["L"] if M <= LABELS_UP_TO else ["L"]
        self.labels = [ax.text(0, 0, n, ha="center", va="bottom", fontsize=LABEL_PT, zorder=6) for n in names]
        self.stamp = ax.text(0.015, 0.985, "", transform=ax.transAxes, ha="left", va="top", fontsize=11,
                             family="monospace", zorder=7,
                             bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.7", alpha=0.9))
        ax.text(0.985, 0.985, title, transform=ax.transAxes, ha="right", va="top", fontsize=10, zorder=7,
                parse_math=False,                       # a '$' in the preset's name is text, not math
                bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.7", alpha=0.9))

    def _grid(self, ax) -> None:
        """The grid's two line sets (drawn anew as the view moves) and a scale bar fixed in the picture."""
        from app.gui.camera import nice
        hw, hh = self.view.half_w, self.view.half_h
        self.cell = cell = nice(2 * max(hw, hh) / 16)
        self.grid = [LineCollection([], colors=col, linewidths=lw, zorder=1)
                     for col, lw in (("0.88", 0.6), ("0.72", 0.9))]
        for g in self.grid:
            ax.add_collection(g)
        frac = cell / (2 * hw)
        ax.plot([0.975 - frac, 0.975], [0.035] * 2, transform=ax.transAxes, color="0.1", lw=3, zorder=7,
                solid_capstyle="butt")
        ax.text(0.975 - frac / 2, 0.045, f"{cell:g} m", transform=ax.transAxes, ha="center", va="bottom",
                fontsize=LABEL_PT, zorder=7)

    def _look(self, c: np.ndarray) -> None:
        """The view centred at c (2,) m: the axes' limits and the grid lines across them."""
        hw, hh = self.view.half_w, self.view.half_h
        self.ax.set_xlim(c[0] - hw, c[0] + hw)
        self.ax.set_ylim(c[1] - hh, c[1] + hh)
        for g, step in zip(self.grid, (self.cell, 2 * self.cell), strict=True):
            xs = np.arange(math.floor((c[0] - hw) / step), math.ceil((c[0] + hw) / step) + 1) * step
            ys = np.arange(math.floor((c[1] - hh) / step), math.ceil((c[1] + hh) / step) + 1) * step
            g.set_segments([[(x, ys[0]), (x, ys[-1])] for x in xs] + [[(xs[0], y), (xs[-1], y)] for y in ys])

    def draw(self, k: int, t: float) -> np.ndarray:
        r = self.r
        P, L = r.poses[k], r.leader[k]
        c = self.view.center(L[:2])
        if np.isfinite(c).all():
            self._centre = c
        self._look(self._centre)
        xy = np.vstack([P[:, :2], L[None, :2]])
        th = np.r_[P[:, 2], L[2]]
        ok = np.isfinite(xy).all(axis=1) & np.isfinite(th)
        hist = np.concatenate([r.poses[:k + 1, :, :2], r.leader[:k + 1, None, :2]], axis=1)   # (k+1, M+1, 2)
        self.trails.set_segments(list(hist.transpose(1, 0, 2)))
        self.bodies.set_verts(list(np.where(ok[:, None, None], _bodies(xy, th, self.sizes), np.nan)))
        slot_xy = L[:2] + self.offsets
        self.slots.set_verts(list(slot_xy[:, None, :] + _RING[None] * 1.3 * self.s))
        pts, cols = edge_arrows(self.A, self.B, P[:, :2], np.asarray(L[:2], float), self.s)
        c = cols / 255.0
        self.edges.set_segments(list(pts[:, :, :2].astype(float)))
        self.edges.set_color(cast(Any, c))
        self.heads.set_verts(list(_heads(pts, self.s)))
        self.heads.set_facecolor(cast(Any, c))
        lab_xy = xy if self.M <= LABELS_UP_TO else xy[-1:]
        for txt, (x, y) in zip(self.labels, lab_xy, strict=True):
            txt.set_position((x, y + 0.55 * self.s))
            txt.set_visible(bool(np.isfinite([x, y]).all()))
        self.stamp.set_text(f"t = {t:6.2f} s")
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[:, :, :3].copy()   # type: ignore[attr-defined]

    def close(self) -> None:
        plt.close(self.fig)


def _scene(result: Result, size: tuple[int, int]) -> _Scene:
    sc = result.scenario
    return _Scene(result, size, f"{sc.preset.name}  ({sc.M} followers)")


def frames(result: Result, fps: float = DEFAULT_FPS, size: tuple[int, int] = DEFAULT_SIZE) -> Iterator[np.ndarray]:
    """The animation's frames (H, W, 3) uint8, one per frame_times entry."""
    times, idx = frame_times(result, fps)
    scene = _scene(result, size)
    try:
        for t, k in zip(times.tolist(), idx.tolist(), strict=True):
            yield scene.draw(k, t)
    finally:
        scene.close()


def _temp_beside(path: Path, suffix: str) -> Path:
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    return Path(name)


def _finish(tmp: Path, path: Path) -> None:
    m = os.umask(0)
    os.umask(m)
    os.chmod(tmp, 0o666 & ~m)
    os.replace(tmp, path)


def write_gif(path, result: Result, fps: float = DEFAULT_FPS, size: tuple[int, int] = DEFAULT_SIZE) -> int:
    """Write the animation as a looping GIF (atomically); returns the number of frames.

    One palette for all frames, taken from the last one (every trail, body and label is in it): the colours
    do not flicker, each frame only maps to it, and the writer stores just what changed between frames."""
    from PIL import Image
    path = Path(path)
    times, idx = frame_times(result, fps)
    scene = _scene(result, size)
    try:
        palette = Image.fromarray(scene.draw(int(idx[-1]), float(times[-1]))).quantize(
            colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        imgs = [Image.fromarray(scene.draw(k, t)).quantize(palette=palette, dither=Image.Dither.NONE)
                for t, k in zip(times.tolist(), idx.tolist(), strict=True)]
    finally:
        scene.close()
    tmp = _temp_beside(path, ".gif")
    try:
        imgs[0].save(tmp, format="GIF", save_all=True, append_images=imgs[1:], duration=1000.0 / fps, loop=0,
                     optimize=False, disposal=1)
        _finish(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return len(imgs)


def write_mp4(path, result: Result, fps: float = DEFAULT_FPS, size: tuple[int, int] = DEFAULT_SIZE) -> int:
    """Write the animation as an H.264 MP4 (yuv420p, plays in browsers), atomically; returns the frame count."""
    import imageio_ffmpeg
    path = Path(path)
    tmp = _temp_beside(path, ".mp4")
    n = 0
    try:
        w = imageio_ffmpeg.write_frames(str(tmp), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                        macro_block_size=1, quality=7, ffmpeg_log_level="error")
        w.send(None)
        try:
            for f in frames(result, fps, size):
                w.send(np.ascontiguousarray(f))
                n += 1
        finally:
            w.close()
        _finish(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return n


def encode(kind: str, result: Result, fps: float = DEFAULT_FPS, size: tuple[int, int] = DEFAULT_SIZE) -> bytes:
    """The animation as bytes ('gif' or 'mp4'), written through a temporary file (for downloads)."""
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"run.{kind}"
        (write_gif if kind == "gif" else write_mp4)(p, result, fps, size)
        return p.read_bytes()
