"""The result of `run` in words, on stdout: converged or not and why, errors, limits, solver, design."""
from __future__ import annotations

import os
from pathlib import Path

from core.metrics import deviation_text, network_text, safety_text

from .common import fmt as _fmt


def human_summary(s: dict, sc, sentences: list[str], out: Path, files: list[str]) -> str:
    """The lines printed after a run: s the summary (json-safe), sentences the analysis, files those written."""
    fin, st, mx = s["final"], s["settling_time"], s["max"]
    lines = [f"{s['name']}: {s['followers']} followers, {s['steps']} steps ({_fmt(s['duration_s'], 'g')} s), "
             f"scheme '{s['scheme']}', solver {s['solver']['method']}"]
    if s["diverged"]:
        lines.append(f"Result: DIVERGED: {s['diverged_reason']}.")
    elif s["converged"]:
        lines.append("Result: CONVERGED: the formation reached its shape around the leader.")
    else:
        why = []
        if fin["e1_max"] is not None and not fin["e1_max"] < 1e-2 or fin["e2_max"] is not None \
                and not fin["e2_max"] < 1e-2:
            why.append(f"final consensus errors e1 {_fmt(fin['e1_max'])}, e2 {_fmt(fin['e2_max'])} (need < 0.01)")
        if not (fin["shape_error"] or 0) < 1e-2:
            why.append(f"shape error {_fmt(fin['shape_error'])} m (need < 0.01 m)")
        if not (fin["centroid_error"] or 0) < 1e-2:
            why.append(f"centroid {_fmt(fin['centroid_error'])} m away from the leader (need < 0.01 m)")
        if s["violations"]:
            why.append(f"{s['violations']} steps broke a limit")
        lines.append("Result: NOT CONVERGED" + (": " + "; ".join(why) if why else "") + ".")
    lines.append(f"  shape error {_fmt(fin['shape_error'])} m, centroid error {_fmt(fin['centroid_error'])} m, "
                 f"heading error {_fmt(fin['heading_error'])} rad (at t = {_fmt(s['duration_s'], 'g')} s)")

    def settle(key):
        v = st[key]
        return f"from {v:.3g} s" if v is not None else "never (within the run)"
    lines.append(f"  consensus errors below 1e-2 {settle('1e-2')}; below 1e-3 {settle('1e-3')}")
    lines.append(f"  peak |v| {_fmt(mx['v'])} m/s (limit {sc.v_max:g}), peak |omega| {_fmt(mx['omega'])} rad/s "
                 f"(limit {sc.omega_max:g})")
    if s["violations"]:
        by = ", ".join(f"{k}: {n}" for k, n in s["violations_by_limit"].items() if n)
        lines.append(f"  limit violations: {s['violations']} steps ({by})")
    else:
        lines.append("  limit violations: none")
    so = s["solver"]
    rps = " / ".join(f"{x:.1f}" for x in so["rounds_per_step"])
    lines.append(f"  solver: {so['iterations']} {so['method']} iterations, {rps} rounds per step "
                 f"(heading / lateral), {so['relaxed_qps']} relaxed and {so['unsolved_qps']} unsolved QPs; "
                 f"{s['wall_time_s']:.1f} s of compute")
    lines.append(f"  QPs as posed: {deviation_text(so['deviations'])}")
    lines.append(f"  bodies: {safety_text(s['safety'])}")
    if "phases" in s:
        from core.timeline import phase_lines
        lines.append(f"Phases (time without a spanning tree: {s['time_without_spanning_tree']:g} s):")
        lines += phase_lines(s["phases"])
    if s.get("network") is not None:
        lines.append(f"  {network_text(s['network'])}")
    lines.append("Design analysis:")
    lines += [f"  - {x}" for x in sentences]
    lines.append(f"Wrote {out}{os.sep}: {', '.join(files)}")
    return "\n".join(lines)
