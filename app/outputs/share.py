"""`run`'s sharing options: the replay page, the animation and the figures' format (no viser imported here
until a replay is asked for).

    --html             replay.html: the run in one self-contained page (app.gui.replay)
    --gif / --mp4      animation.gif / animation.mp4: the top-down scene with a time stamp (animation)
    --fps F            frames per second of simulated time (default 10)
    --size WxH         animation size in pixels (default 800x600)
    --format FMT       png (default), svg or pdf for the figures
    --paper-figures    the paper's figure set, one column wide, as separate files and combined (paper_figures)
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from app.arg_types import number

REPLAY_NAME = "replay.html"
GIF_NAME = "animation.gif"
MP4_NAME = "animation.mp4"
MAX_FPS = 60.0


_fps = number("a frame rate", 0.0, MAX_FPS, rule=f"> 0 and <= {MAX_FPS:g} per second")


def _size(text: str) -> tuple[int, int]:
    from .animation import parse_size
    try:
        return parse_size(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_arguments(r: argparse.ArgumentParser) -> None:
    """The sharing options of the `run` parser."""
    from .animation import DEFAULT_FPS, DEFAULT_SIZE
    from .figures import FORMATS
    g = r.add_argument_group("sharing the run")
    g.add_argument("--html", action="store_true", help=f"also write {REPLAY_NAME}: a replay that plays in any "
                   "browser, offline (play / pause, speed, time slider)")
    g.add_argument("--gif", action="store_true", help=f"also write {GIF_NAME}: the top-down scene with a time stamp")
    g.add_argument("--mp4", action="store_true", help=f"also write {MP4_NAME} (H.264, through imageio-ffmpeg)")
    g.add_argument("--fps", type=_fps, default=DEFAULT_FPS, metavar="F",
                   help=f"animation frames per simulated second (default {DEFAULT_FPS:g}; 1x speed)")
    g.add_argument("--size", type=_size, default=DEFAULT_SIZE, metavar="WxH",
                   help=f"animation size in pixels, even numbers (default {DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]})")
    g.add_argument("--format", choices=FORMATS, default="png", help="file format of the figures (default png)")
    g.add_argument("--paper-figures", action="store_true",
                   help="also write the paper's figures one column wide (trajectories, e1, both components of "
                        "e2, v, omega) as separate files and combined (paper-figures.FMT)")


def file_names(args: argparse.Namespace) -> list[str]:
    """The files these options add to a run's folder."""
    from .paper_figures import names
    out = []
    if getattr(args, "html", False):
        out.append(REPLAY_NAME)
    if getattr(args, "gif", False):
        out.append(GIF_NAME)
    if getattr(args, "mp4", False):
        out.append(MP4_NAME)
    if getattr(args, "paper_figures", False):
        out += names(args.format)
    return out


def frame_problem(args: argparse.Namespace, duration: float) -> str | None:
    """Why the animation asked for cannot be made (too many frames), or None."""
    from .animation import MAX_FRAMES
    if not (getattr(args, "gif", False) or getattr(args, "mp4", False)):
        return None
    n = int(math.floor(duration * args.fps + 1e-9)) + 1
    if n > MAX_FRAMES:
        return (f"--fps: {duration:g} s at {args.fps:g} frames per second is {n} frames, more than the limit of "
                f"{MAX_FRAMES}; lower --fps or --duration")
    return None


def write(args: argparse.Namespace, result, out: Path) -> dict[str, float]:
    """Write the files these options ask for into out; returns {file name: seconds it took}."""
    from .files import write_file
    took: dict[str, float] = {}
    if getattr(args, "paper_figures", False):
        from .paper_figures import paper_figures
        t0 = time.perf_counter()
        figs = paper_figures(result, args.format)
        for name, data in figs.items():
            write_file(out / name, data)
            took[name] = (time.perf_counter() - t0) / len(figs)
    if getattr(args, "html", False):
        from app.gui import replay
        t0 = time.perf_counter()
        replay.write(out / REPLAY_NAME, result)
        took[REPLAY_NAME] = time.perf_counter() - t0
    for flag, name, kind in (("gif", GIF_NAME, "gif"), ("mp4", MP4_NAME, "mp4")):
        if getattr(args, flag, False):
            from . import animation
            t0 = time.perf_counter()
            (animation.write_gif if kind == "gif" else animation.write_mp4)(out / name, result, args.fps, args.size)
            took[name] = time.perf_counter() - t0
    return took


def report(took: dict[str, float], out: Path) -> str:
    """Lines naming each shared file with its size and the time it took ('' when there are none)."""
    groups: dict[str, list[str]] = {}
    for name in took:
        key = "paper figures" if name.startswith("paper-") else name
        groups.setdefault(key, []).append(name)
    lines = []
    for key, names in groups.items():
        size = sum((out / n).stat().st_size for n in names if (out / n).exists())
        secs = sum(took[n] for n in names)
        lines.append(f"  {key}: {size / 1e6:.2f} MB, {secs:.1f} s")
    return ("Shared:\n" + "\n".join(lines) + "\n") if lines else ""
