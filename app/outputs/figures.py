"""The run's figures as PNG bytes (matplotlib, Agg backend), like the paper's Figs. 6-11.

- trajectories.png: leader's path (dashed), followers' paths, the formation at a few instants, the centroid;
- velocities.png / angular_velocities.png: v and omega of every robot (leader included) with the limits;
- errors.png: e1, e2 (z2 and z3 components) per follower and the largest consensus error (log scale).

For more than ``MAX_LINES`` followers a sample of robots is drawn over the min-max envelope of all of
them, so figures stay readable and fast at 1000 robots.
"""
from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from core import metrics  # noqa: E402
from core.timeline import event_times, leader_twist  # noqa: E402

MAX_LINES = 20          # followers drawn one by one; beyond this: envelope + sample
SAMPLE = 8              # followers drawn as lines over the envelope
DPI = 120
LEADER_COLOR = "black"

FIGURE_NAMES = ("trajectories.png", "velocities.png", "angular_velocities.png", "errors.png")


def _sample(M: int) -> np.ndarray:
    """Indices (0-based) of the followers drawn individually."""
    if M <= MAX_LINES:
        return np.arange(M)
    return np.unique(np.linspace(0, M - 1, SAMPLE).round().astype(int))


def _colors(M: int):
    cmap = plt.get_cmap("tab10" if M <= 10 else "tab20")
    return [cmap(i % cmap.N) for i in range(M)]


FORMATS = ("png", "svg", "pdf")
# no creation date in vector files: the same run gives the same bytes
_METADATA = {"png": None, "svg": {"Date": None}, "pdf": {"CreationDate": None}}


def save_figure(fig, fmt: str = "png") -> bytes:
    """The figure as PNG (DPI), SVG or PDF bytes; closes it."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown figure format {fmt!r} (one of {', '.join(FORMATS)})")
    buf = io.BytesIO()
    with plt.rc_context({"svg.hashsalt": "formation-designer"}):
        fig.savefig(buf, format=fmt, dpi=DPI, metadata=_METADATA[fmt])
    plt.close(fig)
    return buf.getvalue()


def _title(result) -> str:
    sc = result.scenario
    return f"{sc.preset.name} ({sc.M} followers, scheme '{sc.scheme}', Q = {sc.Q:g}, R = {sc.R:g})"


def _snapshot_indices(K1: int, n: int = 4) -> list[int]:
    if K1 <= 1:
        return [0]
    return sorted(set(np.linspace(0, K1 - 1, n).round().astype(int).tolist()))


def _hull(points: np.ndarray) -> np.ndarray | None:
    """Convex hull vertices in order (closed), or None for fewer than 3 distinct non-collinear points."""
    pts = np.unique(points[np.isfinite(points).all(axis=1)], axis=0)
    if len(pts) < 3:
        return None
    # Andrew's monotone chain: no scipy.spatial dependency, robust to collinear points.
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, ...]] = []
    upper: list[tuple[float, ...]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(tuple(p))
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(tuple(p))
    hull = lower[:-1] + upper[:-1]
    if len(hull) < 3:
        return None
    return np.array(hull + [hull[0]])


def _formation_outline(pos: np.ndarray, offsets: np.ndarray) -> np.ndarray | None:
    """Polygon joining the followers in the angular order of their slots (when the slots form a convex
    polygon, like the paper's pentagon), else the convex hull of the positions."""
    M = len(pos)
    if 3 <= M <= MAX_LINES:
        c = offsets.mean(axis=0)
        hull = _hull(offsets)
        if hull is not None and len(hull) - 1 == len(np.unique(offsets, axis=0)) == M:
            order = np.argsort(np.arctan2(offsets[:, 1] - c[1], offsets[:, 0] - c[0]))
            return np.vstack([pos[order], pos[order[:1]]])
    return _hull(pos)


def _label_directions(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Unit offsets for the time labels: away from the path's middle; a label whose point is close to an
    earlier one goes to the other side so the two do not overlap."""
    mid = np.nanmean(path, axis=0)
    span = float(np.nanmax(np.ptp(path, axis=0))) if len(path) > 1 else 1.0
    out = []
    for n, p in enumerate(points):
        d = p - mid
        norm = float(np.hypot(*d))
        d = d / norm if norm > 1e-12 else np.array([0.0, 1.0])
        if any(np.hypot(*(p - q)) < 0.15 * max(span, 1e-9) for q in points[:n]):
            d = -d
        out.append(d)
    return np.array(out)


def trajectories_png(result, fmt: str = "png") -> bytes:
    """PNG of the leader's and followers' paths in the plane (x, y in m) of a core Result."""
    sc = result.scenario
    P, L = result.poses, result.leader
    K1, M = P.shape[0], P.shape[1]
    show = _sample(M)
    cols = _colors(len(show))
    fig, ax = plt.subplots(figsize=(8, 7), layout="constrained")
    ax.plot(L[:, 0], L[:, 1], "--", color=LEADER_COLOR, lw=1.5, label="leader path", zorder=3)
    for c, i in zip(cols, show, strict=True):
        ax.plot(P[:, i, 0], P[:, i, 1], "-", color=c, lw=1.0, label=f"R{i + 1}" if M <= 10 else None)
    if M > 10:
        ax.plot([], [], "-", color="gray", lw=1.0,
                label=f"{len(show)} of {M} follower paths" if M > MAX_LINES else f"follower paths (R1..R{M})")
    cen = P[:, :, :2].mean(axis=1)
    ax.plot(cen[:, 0], cen[:, 1], ":", color="tab:red", lw=1.5, label="followers' centroid", zorder=3)
    snaps = _snapshot_indices(K1)
    ms = 5 if M <= MAX_LINES else max(1.0, 12.0 / np.sqrt(M))
    label_dir = _label_directions(L[snaps, :2], L[:, :2])
    for n, k in enumerate(snaps):
        pos = P[k, :, :2]
        outline = _formation_outline(pos, sc.offsets)
        if outline is not None:
            ax.plot(outline[:, 0], outline[:, 1], "-", color="0.35", lw=0.9, alpha=0.8,
                    label="formation at " + ", ".join(f"{result.t[j]:.4g}" for j in snaps) + " s"
                    if n == 0 else None)
        if M <= MAX_LINES:
            ax.scatter(pos[:, 0], pos[:, 1], s=18, c=cols, edgecolors="k", linewidths=0.4, zorder=4)
        else:
            ax.scatter(pos[:, 0], pos[:, 1], s=ms ** 2, c="tab:blue", alpha=0.6, linewidths=0, zorder=4)
        ax.plot(*L[k, :2], marker=(3, 0, np.degrees(L[k, 2]) - 90), ms=10, color=LEADER_COLOR,
                ls="none", zorder=5, label="leader" if n == 0 else None)
        ax.plot(*cen[k], "x", color="tab:red", ms=8, mew=1.5, zorder=5, label="centroid" if n == 0 else None)
        ax.annotate(f"t = {result.t[k]:.4g} s", L[k, :2], textcoords="offset points",
                    xytext=label_dir[n] * 16, ha="center", va="center", fontsize=8,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.7), zorder=6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Trajectories\n" + _title(result), fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best", framealpha=0.85)
    return save_figure(fig, fmt)


def follower_lines(ax, t, Y, steps: bool = False, lw: float = 1.0, label=lambda i: f"R{i + 1}",
                   range_label: str = "range over all {M} followers") -> str:
    """Per-follower lines of Y (K, M) over t (K,) s; beyond MAX_LINES followers a sample of them over the
    shaded range of all. Returns the drawstyle used (steps: inputs held over each period)."""
    M = Y.shape[1]
    show = _sample(M)
    ds = "steps-post" if steps else "default"
    if M > MAX_LINES:
        with np.errstate(all="ignore"):
            lo, hi = np.nanmin(Y, axis=1), np.nanmax(Y, axis=1)
        ax.fill_between(t, lo, hi, color="tab:blue", alpha=0.2, lw=0, step="post" if steps else None,
                        label=range_label.format(M=M))
    for c, i in zip(_colors(len(show)), show, strict=True):
        ax.plot(t, Y[:, i], color=c, lw=lw, drawstyle=ds, label=label(i))
    return ds


def _series_panel(ax, t, Y, leader=None, steps=False, unit="", name=""):
    """Per-follower lines (or envelope + sample) of Y (K, M) on ax."""
    ds = follower_lines(ax, t, Y, steps)
    if leader is not None:
        ax.plot(t, leader, "--", color=LEADER_COLOR, lw=1.5, drawstyle=ds, label="leader")
    ax.set_ylabel(f"{name} ({unit})" if unit else name)
    ax.grid(True, alpha=0.3)


def _limit_lines(ax, data: np.ndarray, lo: float, hi: float, name: str, unit: str):
    """Dashed limit lines; limits far outside the data are named instead of squashing the plot."""
    fin = data[np.isfinite(data)]
    dmin, dmax = (float(fin.min()), float(fin.max())) if len(fin) else (0.0, 0.0)
    span = max(dmax - dmin, 1e-9)
    pad = 0.08 * span
    shown, hidden = [], []
    for val, _lab in ((hi, f"{name} max"), (lo, f"{name} min")):
        if dmin - 0.6 * span <= val <= dmax + 0.6 * span:
            ax.axhline(val, color="tab:red", ls="-.", lw=1.0)
            shown.append(val)
        else:
            hidden.append(f"{val:g}")
    ymin = min([dmin - pad] + shown)
    ymax = max([dmax + pad] + shown)
    ax.set_ylim(ymin - 0.03 * (ymax - ymin), ymax + 0.03 * (ymax - ymin))
    if shown:
        ax.plot([], [], color="tab:red", ls="-.", lw=1.0, label=f"limits {lo:g} / {hi:g} {unit}")
    if hidden:
        ax.text(0.99, 0.02, f"limits {lo:g} / {hi:g} {unit} (outside the plotted range)",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=8, color="tab:red")


def _event_lines(axes, sc) -> None:
    """Grey vertical lines at the times a changing scenario changes (core.timeline; none otherwise)."""
    for k, te in enumerate(event_times(sc)):
        for ax in axes:
            ax.axvline(te, color="0.5", ls="-", lw=0.8, alpha=0.7, label="scenario change" if k == 0 else None)


def _input_png(result, which: str, fmt: str = "png") -> bytes:
    sc = result.scenario
    K = result.steps
    fig, ax = plt.subplots(figsize=(9, 4.8), layout="constrained")
    if K == 0:
        ax.text(0.5, 0.5, "no steps simulated", ha="center", va="center", transform=ax.transAxes)
        return save_figure(fig, fmt)
    # Inputs are held over each period: draw them as steps, extended to the final time.
    t = result.t
    if which == "v":
        Y, lead, lo, hi, name, unit = result.v, sc.v_L, sc.v_min, sc.v_max, "v", "m/s"
        title = "Linear velocities"
    else:
        Y, lead, lo, hi, name, unit = result.omega, sc.omega_L, -sc.omega_max, sc.omega_max, "ω", "rad/s"
        title = "Angular velocities"
    Yx = np.vstack([Y, Y[-1:]])
    twist = leader_twist(sc, K, t[0])[0 if which == "v" else 1]      # the leader's schedule, if it has one
    lead = np.append(twist, twist[-1])
    _series_panel(ax, t, Yx, leader=lead, steps=True, unit=unit, name=name)
    _limit_lines(ax, np.concatenate([Yx.ravel(), lead]), lo, hi, name, unit)
    _event_lines([ax], sc)
    ax.set_xlabel("t (s)")
    ax.set_xlim(t[0], t[-1])
    ax.set_title(f"{title}\n" + _title(result), fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=1 if sc.M <= 10 else 2,
              framealpha=0.85)
    return save_figure(fig, fmt)


def velocities_png(result, fmt: str = "png") -> bytes:
    """PNG (or fmt) of the linear velocities v (m/s) over t (s), with the limits."""
    return _input_png(result, "v", fmt)


def angular_velocities_png(result, fmt: str = "png") -> bytes:
    """PNG (or fmt) of the angular velocities omega (rad/s) over t (s), with the limits."""
    return _input_png(result, "omega", fmt)


def errors_png(result, fmt: str = "png") -> bytes:
    """PNG of the consensus errors over t (s): e1 (rad), e2's z2 and z3 (m), and the largest of them (log)."""
    t = result.t
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True, layout="constrained")
    _series_panel(axes[0], t, result.e1, unit="rad", name="e1 (heading)")
    _series_panel(axes[1], t, result.e2[:, :, 0], unit="m", name="e2, z2 component")
    _series_panel(axes[2], t, result.e2[:, :, 1], unit="m", name="e2, z3 component")
    axes[0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                   ncol=1 if result.scenario.M <= 10 else 2, framealpha=0.85)
    err = metrics.consensus_error(result)
    ax = axes[3]
    with np.errstate(all="ignore"):
        pos = np.where(err > 0, err, np.nan)
    ax.semilogy(t, pos, color="tab:blue", lw=1.3, label="largest |e1|, |e2|\n(all followers)")
    for tol, c in ((1e-2, "tab:orange"), (1e-3, "tab:green")):
        ax.axhline(tol, color=c, ls="--", lw=1.0, label=f"{tol:g}")
        ts = metrics.settling_time(t, err, tol)
        if ts is not None:
            ax.axvline(ts, color=c, ls=":", lw=1.0)
            right = ts > t[0] + 0.75 * (t[-1] - t[0])
            ax.annotate(f"< {tol:g} from {ts:.3g} s", (ts, tol), textcoords="offset points",
                        xytext=(-4 if right else 4, 4), ha="right" if right else "left", fontsize=8, color=c)
    _event_lines(axes, result.scenario)
    ax.set_ylabel("max consensus error")
    ax.set_xlabel("t (s)")
    ax.set_xlim(t[0], t[-1] if len(t) > 1 else t[0] + 1)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.85)
    fig.suptitle("Consensus errors\n" + _title(result), fontsize=10)
    return save_figure(fig, fmt)


def figure_names(fmt: str = "png") -> tuple[str, ...]:
    """FIGURE_NAMES with the extension of fmt."""
    return tuple(n.rsplit(".", 1)[0] + "." + fmt for n in FIGURE_NAMES)


def all_figures(result, fmt: str = "png") -> dict[str, bytes]:
    """{file name: bytes} for every figure, as PNG (default), SVG or PDF."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown figure format {fmt!r} (one of {', '.join(FORMATS)})")
    figs = (trajectories_png(result, fmt), velocities_png(result, fmt), angular_velocities_png(result, fmt),
            errors_png(result, fmt))
    return dict(zip(figure_names(fmt), figs, strict=True))
