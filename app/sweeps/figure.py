"""The plot of a sweep (sweep.png): the spec's y against x, one line per combination of the other varied
values, with the 95 % interval over the samples."""
from __future__ import annotations


def sweep_figure(table, plot: dict, samples: int, title: str) -> bytes:
    """The plot request as PNG bytes: y against x, one line per combination of the other varied values
    (the color path's value sets the colour, the rest the line style), with the 95 % interval (shaded)
    when samples > 1. table: app.sweeps.table.plot_table."""
    from app.outputs.figures import plt, save_figure
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in table["x"])
    cats = list(dict.fromkeys(table["x"])) if not numeric else []
    colors = {c: f"C{i % 10}" for i, c in enumerate(dict.fromkeys(table["color"]))}
    styles = ("-", "--", ":", "-.")
    seen: dict = {}
    for label, g in table.groupby("line", sort=False, dropna=False):
        xs = g["x"].astype(float) if numeric else [cats.index(v) for v in g["x"]]
        c = colors[g["color"].iloc[0]]
        ls = styles[seen.setdefault(c, []).__len__() % len(styles)]
        seen[c].append(label)
        mean = g["mean"].where(g["mean"] > 0) if plot.get("logy") else g["mean"]   # 0 has no place on a log axis
        ax.plot(xs, mean, marker="o", color=c, ls=ls, label=label or None)
        if samples > 1:
            ax.fill_between(xs, g["lo"], g["hi"], color=c, alpha=0.2, lw=0)
    if not numeric:
        ax.set_xticks(range(len(cats)), [str(c) for c in cats])
    if plot.get("logx") and numeric:
        ax.set_xscale("log")
    if plot.get("logy"):
        ax.set_yscale("log")
    ax.set_xlabel(plot["x"])
    ax.set_ylabel(plot["y"] + (" (mean, 95 % interval)" if samples > 1 else "")
                  + (" (values <= 0 not drawn)" if plot.get("logy") and (table["mean"] <= 0).any() else ""))
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    if table["line"].ne("").any():
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, "png")
