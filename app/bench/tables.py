"""The bench's Markdown tables: figures rounded, ratios side by side."""
from __future__ import annotations


def _with_ratio(rows):
    """Each row's per-step time (wall clock and CPU) over its group's first row (the same design without a
    safety section)."""
    base = cbase = None
    for row in rows:
        if "no safety section" in row["case"]:
            base, cbase = row["per_step_ms"], row.get("cpu_ms")
        row["ratio"] = row["per_step_ms"] / base if base else None
        row["cpu_ratio"] = row["cpu_ms"] / cbase if row.get("cpu_ms") is not None and cbase else None
    return rows


def _fmt(v, nd=3):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}g}"
    if isinstance(v, list):
        return "/".join(f"{x:.1f}" for x in v)
    return str(v)


def table(rows, cols, title):
    """Plain-text table of rows (dicts); cols are (key, heading) pairs."""
    head = [c[1] for c in cols]
    body = [[_fmt(r[c[0]]) for c in cols] for r in rows]
    w = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    lines = [title, "  ".join(h.ljust(w[i]) for i, h in enumerate(head)), "  ".join("-" * x for x in w)]
    lines += ["  ".join(b[i].ljust(w[i]) for i in range(len(w))) for b in body]
    return "\n".join(lines)
