"""A run as one self-contained HTML replay: viser's own scene recording and embedded player.

The scene is drawn by the designer's own ``SceneView`` (same bodies, colours, slots, edge arrows and
labels) on a private, short-lived viser server bound to 127.0.0.1; viser's ``StateSerializer`` records
every scene message with its time, and ``as_html`` embeds the recording (zstd + msgpack, base64) into
viser's bundled client, whose playback bar has play / pause, the time (s), a time slider and the speed.
The page makes no request: everything it needs is inside the file. The recorded camera follows the formation
(``app.outputs.framing.follow``, as the designer's default Follow-leader view), in the part of the page the
caption and the playback bar leave free; a small script names the playback controls (aria-label, title).

Replay time is simulated time: sample k is shown from t_k (s) on. Trails are one small line-segment node
per sample (the segments from the previous sample to this one), so the file grows linearly with the run,
not quadratically as a trail re-sent whole every frame would.

``decode`` reads a recording back (for tests and tools): the messages with their times.
"""
from __future__ import annotations

import base64
import contextlib
import html
import io
import math
import re
from dataclasses import dataclass
from typing import Any

import msgspec
import numpy as np
import viser
import zstandard

from core import metrics
from core.simulate import Result

from ..outputs import files as outputs
from ..outputs import framing
from . import camera, look
from .look import LABELS_UP_TO, LEADER_COLOR
from .scene import SceneView

CAPTION_PX = 360.0          # the caption's width (top right) and the playback bar's height, CSS px at 1280 x 800
BAR_PX = 40.0
REPLAY_RATE = 10.0          # samples per simulated second at most (every sample of a run with T >= 0.1 s)
EMBED_RE = re.compile(r'window\.__VISER_EMBED_DATA__="([A-Za-z0-9+/=]*)"')


@dataclass(frozen=True)
class Replay:
    """An exported replay: the HTML text and the sample indices it shows (into the Result's t)."""
    html: str
    samples: np.ndarray


def sample_indices(t: np.ndarray, rate: float = REPLAY_RATE) -> np.ndarray:
    """Indices into t (K+1,) s: every stride-th sample so at most ``rate`` per second, and always the last."""
    if len(t) < 2:
        return np.arange(len(t))
    T = float(t[1] - t[0])
    stride = max(1, int(math.ceil(1.0 / (rate * T) - 1e-9))) if T > 0 else 1
    idx = np.arange(0, len(t), stride)
    if idx[-1] != len(t) - 1:
        idx = np.r_[idx, len(t) - 1]
    return idx


def key_figures(result: Result) -> list[tuple[str, str]]:
    """(label, value) pairs shown on the replay's page: the run's outcome in a few numbers."""
    sc = result.scenario
    err = metrics.consensus_error(result)
    shape = metrics.shape_error(result.poses[-1:], sc.offsets)
    st = metrics.settling_time(result.t, err, 1e-2)
    finite = np.isfinite(result.v).all() and np.isfinite(result.omega).all()
    vmax = float(np.abs(result.v).max(initial=0.0)) if finite else float("nan")
    wmax = float(np.abs(result.omega).max(initial=0.0)) if finite else float("nan")

    def g(x: float, unit: str) -> str:
        return f"{x:.3g} {unit}" if math.isfinite(x) else "n/a"
    return [
        ("followers", f"{sc.M}, scheme '{sc.scheme}', solver {sc.method}"),
        ("time", (f"0 to {float(result.t[-1]):g} s" if result.t[0] == 0 else
                  f"{float(result.t[0]):g} to {float(result.t[-1]):g} s (the last part of the run; the replay's "
                  "clock starts at 0)") + f" in steps of T = {sc.T:g} s"),
        ("final shape error", g(float(np.asarray(shape).ravel()[0]), "m")),
        ("final consensus error", f"{float(err[-1]):.3g}" if math.isfinite(float(err[-1])) else "n/a"),
        ("consensus error < 0.01", f"from {st:.3g} s" if st is not None else "never (within the run)"),
        ("peak |v|, |ω|", f"{g(vmax, 'm/s')}, {g(wmax, 'rad/s')}"),
    ]


# viser's playback bar is icons and bare inputs: give each control an accessible name (aria-label and title),
# again whenever the client redraws it (the play / pause icon swaps). No request, nothing outside the page.
NAMES_SCRIPT = """<script>(() => {
  const set = (e, name) => { if (e && e.getAttribute('aria-label') !== name) {
    e.setAttribute('aria-label', name); e.setAttribute('title', name); } };
  const name = () => {
    const slider = document.querySelector('.mantine-Slider-root');
    let bar = slider && slider.parentElement;
    while (bar && !bar.querySelector('.mantine-Select-input')) bar = bar.parentElement;
    if (!bar) return;
    const play = [...bar.querySelectorAll('button')].find(b => b.getAttribute('aria-label') !== 'Show scene tree');
    const paused = play && /play/i.test(play.innerHTML) && !/pause/i.test(play.innerHTML);
    set(play, paused ? 'Play' : 'Pause');
    set(bar.querySelector('.mantine-NumberInput-input'), 'Time (s)');
    set(bar.querySelector('.mantine-Select-input'), 'Playback speed');
    set(bar.querySelector('[role=slider]'), 'Time slider');
    set(slider, 'Time slider');
  };
  new MutationObserver(name).observe(document.documentElement, {subtree: true, childList: true});
  name(); })();</script>"""


def _caption(result: Result) -> str:
    """A static box with the preset's name and the key figures, opaque, at the top right: viser's "Software
    WebGL" notice opens at the top left (at the top left, the notice showed through the box)."""
    rows = "".join(f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>" for k, v in key_figures(result))
    name = html.escape(result.scenario.preset.name)
    return ('<div id="fd-caption" style="position:fixed;top:10px;right:10px;z-index:1000;max-width:26em;'
            'background:#fff;border:1px solid #ccc;border-radius:6px;padding:6px 10px;'
            'font:13px system-ui,sans-serif;color:#222;pointer-events:none">'
            f'<div id="fd-name" style="font-weight:600;font-size:15px">{name}</div>'
            '<div style="color:#555">Formation Designer replay: play / pause, speed and the time slider below</div>'
            f'<table id="fd-figures" style="border-spacing:8px 1px;margin-left:-8px">{rows}</table></div>')


def _framing(P: np.ndarray, L: np.ndarray, offsets: np.ndarray, body: float, below: float,
             size_wh: tuple[float, float]) -> tuple[np.ndarray, float, camera.Grid]:
    """The formation followed from straight above (``framing.follow``, as the designer's Follow-leader view) in
    the part of the page the caption (top right) and the playback bar (bottom) leave free: (the camera's
    look_at relative to the leader (2,) m, its height m, a ground grid under the whole run); P (K+1, M, 3) and
    L (K+1, 3) the poses, offsets (M, 2) m the slots, body the body size m, below m the scale bar under the
    leader. A diverged run's runaway part (beyond 1 km of the start) is not under the grid."""
    W, H = size_wh
    free = (max(W - CAPTION_PX, 0.5 * W), H - BAR_PX)
    view = framing.follow(P, L, offsets, body, free, also=np.array([[0.0, -below - 2 * body]]))
    m_px = 2 * view.half_h / free[1]
    height = (H * m_px / 2) / math.tan(camera.FOV / 2)
    look = view.offset + np.array([(W - free[0]) / 2 * m_px, -BAR_PX / 2 * m_px])   # the view's centre mid-free
    xy = np.vstack([P[:, :, :2].reshape(-1, 2), L[:, :2]])
    xy = xy[np.isfinite(xy).all(axis=1)]
    xy = xy[np.abs(xy - L[0, :2]).max(axis=1) < 1e3] if len(xy) else xy
    if not len(xy):
        xy = L[:1, :2]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    c = (lo + hi) / 2
    span = 2 * max(view.half_w, view.half_h)
    cell = camera.nice(span / 10)
    sec = 2 * cell
    grid = camera.Grid(center=(round(c[0] / sec) * sec, round(c[1] / sec) * sec),
                       width=float((hi - lo).max()) + 3 * span + 2 * sec, cell=cell, section=sec)
    return look, height, grid


def record(result: Result, rate: float = REPLAY_RATE, size_wh: tuple[float, float] = (1280.0, 800.0)) -> Replay:
    """The replay of a run (a core Result): see the module docstring. Takes a free 127.0.0.1 port briefly."""
    sc = result.scenario
    p = sc.preset
    idx = sample_indices(result.t, rate)
    with contextlib.redirect_stdout(io.StringIO()):       # viser prints a banner even when not verbose
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = SceneView(server.scene, lambda *a: None, lambda *a: None)
        view.rebuild(p)
        view.show_design(p, "Off", True, set())
        if sc.M > LABELS_UP_TO:              # a hundred names cover the formation: as in the animation
            for r in view.robots:
                r.label.visible = False
        reach = float(np.abs(sc.offsets).max(initial=0.0))
        view.show_scale(camera.nice(max(reach, 0.05)), reach + 3 * view.size)
        P, L = result.poses, result.leader
        look_off, height, grid = _framing(P, L, sc.offsets, view.size, reach + 3 * view.size, size_wh)
        view.show_grid(grid.center, grid.width, grid.cell, grid.section)
        cam = server.initial_camera
        cam.up = (0.0, 0.0, 1.0)
        cam.fov = camera.FOV
        cols = np.array([look.color(i) for i in range(sc.M)] + [LEADER_COLOR], np.uint8)
        trail_cols = np.repeat(cols[:, None, :], 2, axis=1)
        ser = server.get_scene_serializer()
        prev = None
        for n, k in enumerate(idx.tolist()):
            if n:
                ser.insert_sleep(float(result.t[k] - result.t[idx[n - 1]]))
            with server.atomic():
                _look(server, L[k, :2] + look_off, height)
                view.show_state(P[k], L[k], move_slots=True, exact=True)
                view.show_edges(sc.A, sc.B, P[k], L[k], True)
                xy = np.vstack([P[k, :, :2], L[k, None, :2]])
                if prev is not None and np.isfinite(xy).all() and np.isfinite(prev).all():
                    seg = np.zeros((len(xy), 2, 3), np.float32)
                    seg[:, 0, :2], seg[:, 1, :2], seg[:, :, 2] = prev, xy, look.Z_TRAIL
                    server.scene.add_line_segments(f"/trail/{n:06d}", seg, trail_cols, thickness=3.5,
                                                   thickness_units="screen")
                prev = xy
        ser.insert_sleep(0.0)
        page = ser.as_html()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    title = f"{html.escape(p.name)} - Formation Designer replay"
    page = page.replace("<title>Viser</title>", f"<title>{title}</title>", 1)
    body_end = page.rindex("</body>")
    page = page[:body_end] + _caption(result) + NAMES_SCRIPT + page[body_end:]
    return Replay(html=page, samples=idx)


def _look(server: viser.ViserServer, at: np.ndarray, height: float) -> None:
    """The recorded camera straight above at (2,) m at height m (a hair south: 'up' is +y on screen); a
    non-finite at (a diverged leader) leaves it where it was. viser's public camera setters send 'initial'
    messages, which its player applies once only: these are sent as a camera move (viser 1.1.1's messages)."""
    from viser import _messages as vm
    if np.isfinite(at).all():
        send = server.initial_camera._broadcast
        send(vm.SetCameraPositionMessage((float(at[0]), float(at[1] - 0.01 * height), float(height)), initial=False))
        send(vm.SetCameraLookAtMessage((float(at[0]), float(at[1]), 0.0), initial=False))


def write(path, result: Result, rate: float = REPLAY_RATE) -> Replay:
    """Record the replay of result and write it to path atomically; returns it."""
    rep = record(result, rate)
    outputs.write_file(path, rep.html)
    return rep


# ------------------------------------------------------------------ reading a recording back

def _resolve(obj: Any, buffers: list[memoryview]) -> Any:
    """Binary placeholders of viser's wire format replaced by flat numpy arrays of the recorded dtype."""
    if isinstance(obj, dict):
        if "__binary_index" in obj and "dtype" in obj:
            return np.frombuffer(buffers[int(obj["__binary_index"])], dtype=np.dtype(obj["dtype"]))
        return {k: _resolve(v, buffers) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_resolve(v, buffers) for v in obj]
    return obj


def decode(page_or_bytes: str | bytes) -> tuple[float, list[tuple[float, dict]]]:
    """(duration s, [(time s, message dict)]) of a replay page (its embedded data) or of .viser bytes."""
    if isinstance(page_or_bytes, str):
        m = EMBED_RE.search(page_or_bytes)
        if m is None:
            raise ValueError("no viser recording in this page")
        raw = base64.b64decode(m.group(1))
    else:
        raw = page_or_bytes
    inner_size = int.from_bytes(raw[:8], "little")
    inner = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(raw[8:])).read(inner_size)
    n = int.from_bytes(inner[:8], "little")
    meta = msgspec.msgpack.decode(inner[8:8 + n])
    buffers: list[memoryview] = []
    off = 8 + n
    for length in meta["binaryBufferLengths"]:
        off = (off + 7) // 8 * 8
        buffers.append(memoryview(inner)[off:off + length])
        off += length
    msgs = [(float(t), _resolve(m, buffers)) for t, m in meta["messages"]]
    return float(meta["durationSeconds"]), msgs
