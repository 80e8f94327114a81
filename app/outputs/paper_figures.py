"""The paper's figure set (Xiao & Chen 2019, Figs. 6-11) for a two-column paper: one file per figure
and all of them in one, in the paper's notation (x, y; e_1; the two components of e_2; v, omega).

Sizes: a single figure is one column wide (``COLUMN_IN`` = 3.5 in), the combined one the page width
(``PAGE_IN`` = 7.16 in), 8 pt text, so they go in without scaling. Legends sit below the axes, outside
them, and the formation's snapshot times are named in the legend, so nothing is drawn over the data
or the axes; tests/test_share.py checks this on the rendered figures.

Files (``paper_figures(result, fmt)``): paper-trajectories, paper-e1, paper-e2-z2, paper-e2-z3, paper-v,
paper-omega and paper-figures (the combined one), each ``.png``, ``.svg`` or ``.pdf``.
"""
from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from core.simulate import Result  # noqa: E402

from .figures import (  # noqa: E402
    LEADER_COLOR,
    MAX_LINES,
    _colors,
    _formation_outline,
    _sample,
    _snapshot_indices,
    follower_lines,
    save_figure,
)

COLUMN_IN = 3.5
PAGE_IN = 7.16
RC: dict[Any, Any] = {"font.size": 8, "axes.labelsize": 8, "axes.titlesize": 8, "legend.fontsize": 7,
                      "xtick.labelsize": 7, "ytick.labelsize": 7, "lines.linewidth": 1.0, "axes.linewidth": 0.6,
                      "mathtext.fontset": "cm",
                      "svg.fonttype": "none", "pdf.fonttype": 42}
PANELS = ("trajectories", "e1", "e2-z2", "e2-z3", "v", "omega")


def _legend(ax, ncol: int) -> None:
    """The legend below the axes (outside them), in ncol columns."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        # anchored at the axes' bottom edge, a fixed 4 font sizes (~28 pt) below it: clear of the tick
        # labels and the x label whatever the axes' height
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol, frameon=False,
                  handlelength=1.6, columnspacing=1.0, borderaxespad=4.0)


def _ncol(n: int) -> int:
    return min(max(n, 1), 4)


def _trajectories(ax, result: Result) -> None:
    sc = result.scenario
    P, L = result.poses, result.leader
    M = P.shape[1]
    show = _sample(M)
    cols = _colors(len(show))
    ax.plot(L[:, 0], L[:, 1], "--", color=LEADER_COLOR, lw=1.1, label="leader", zorder=3)
    for c, i in zip(cols, show, strict=True):
        ax.plot(P[:, i, 0], P[:, i, 1], "-", color=c, lw=0.9, label=f"$R_{{{i + 1}}}$" if M <= 10 else None)
    if M > 10:
        ax.plot([], [], "-", color="gray", lw=0.9, label=f"{len(show)} of {M} followers" if M > MAX_LINES
                else f"followers $R_1$..$R_{{{M}}}$")
    snaps = _snapshot_indices(len(result.t))
    for n, k in enumerate(snaps):
        outline = _formation_outline(P[k, :, :2], sc.offsets)
        if outline is not None:
            times = ", ".join(f"{result.t[j]:.3g}" for j in snaps)
            ax.plot(outline[:, 0], outline[:, 1], "-", color="0.35", lw=0.7, alpha=0.8,
                    label=f"formation at $t$ = {times} s" if n == 0 else None)
        ax.plot(*L[k, :2], marker=(3, 0, np.degrees(L[k, 2]) - 90), ms=6, color=LEADER_COLOR, ls="none", zorder=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("$x$ (m)")
    ax.set_ylabel("$y$ (m)")
    ax.grid(True, alpha=0.3, lw=0.4)


def _series(ax, t: np.ndarray, Y: np.ndarray, ylabel: str, leader: float | None = None,
            limits: tuple[float, float] | None = None, steps: bool = False) -> None:
    """Per-follower lines (a sample over the range beyond MAX_LINES) of Y (K, M) over t (K,) s."""
    ds = follower_lines(ax, t, Y, steps, lw=0.9, label=lambda i: f"$R_{{{i + 1}}}$",
                        range_label="range of all {M}")
    if leader is not None:
        ax.plot(t, np.full(len(t), leader), "--", color=LEADER_COLOR, lw=1.1, drawstyle=ds, label="leader")
    if limits is not None:
        fin = Y[np.isfinite(Y)]
        span = float(np.ptp(fin)) if fin.size else 1.0
        lo_d, hi_d = (float(fin.min()), float(fin.max())) if fin.size else (0.0, 0.0)
        drawn = False
        for lim in limits:
            if lo_d - 0.6 * span <= lim <= hi_d + 0.6 * span:      # a limit far away would flatten the signal
                ax.axhline(lim, color="tab:red", ls="-.", lw=0.8)
                drawn = True
        if drawn:
            ax.plot([], [], color="tab:red", ls="-.", lw=0.8, label="limits")
    ax.set_xlabel("$t$ (s)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(t[0], t[-1] if len(t) > 1 else t[0] + 1)
    ax.grid(True, alpha=0.3, lw=0.4)


def _draw(ax, result: Result, panel: str) -> None:
    sc = result.scenario
    t = result.t
    if panel == "trajectories":
        _trajectories(ax, result)
    elif panel == "e1":
        _series(ax, t, result.e1, "$e_1$ (rad)")
    elif panel == "e2-z2":
        _series(ax, t, result.e2[:, :, 0], r"$e_2$, $z_2$ component (m)")
    elif panel == "e2-z3":
        _series(ax, t, result.e2[:, :, 1], r"$e_2$, $z_3$ component (m)")
    elif panel in ("v", "omega"):
        Y = result.v if panel == "v" else result.omega
        Yx = np.vstack([Y, Y[-1:]]) if len(Y) else np.zeros((len(t), sc.M))
        if panel == "v":
            _series(ax, t, Yx, "$v$ (m/s)", sc.v_L, (sc.v_min, sc.v_max), steps=True)
        else:
            _series(ax, t, Yx, r"$\omega$ (rad/s)", sc.omega_L, (-sc.omega_max, sc.omega_max), steps=True)
    else:
        raise ValueError(f"unknown panel {panel!r}")


def _entries(ax) -> int:
    return len(ax.get_legend_handles_labels()[1])


def figure(result: Result, panel: str):
    """One panel as its own one-column figure (matplotlib Figure)."""
    with plt.rc_context(RC):
        h = 3.4 if panel == "trajectories" else 2.6
        fig, ax = plt.subplots(figsize=(COLUMN_IN, h), layout="constrained")
        _draw(ax, result, panel)
        _legend(ax, _ncol(_entries(ax)))
    return fig


def combined(result: Result):
    """All six panels in one page-wide figure, (a)..(f)."""
    with plt.rc_context(RC):
        fig, axes = plt.subplots(3, 2, figsize=(PAGE_IN, 7.6), layout="constrained")
        for n, (ax, panel) in enumerate(zip(axes.ravel(), PANELS, strict=True)):
            _draw(ax, result, panel)
            _legend(ax, _ncol(_entries(ax)))
            ax.set_title(f"({'abcdef'[n]})", loc="left", fontsize=8)
    return fig


def paper_figures(result: Result, fmt: str = "png") -> dict[str, bytes]:
    """{file name: bytes} of the six separate figures and the combined one, in fmt (png, svg or pdf)."""
    out = {}
    with plt.rc_context(RC):
        for panel in PANELS:
            out[f"paper-{panel}.{fmt}"] = save_figure(figure(result, panel), fmt)
        out[f"paper-figures.{fmt}"] = save_figure(combined(result), fmt)
    return out


def names(fmt: str) -> list[str]:
    """The file names paper_figures writes in fmt."""
    return [f"paper-{p}.{fmt}" for p in PANELS] + [f"paper-figures.{fmt}"]
