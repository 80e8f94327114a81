"""`formation-designer check PRESET`: the design in words and what to expect from it (the analysis)."""
from __future__ import annotations

import logging
import time

from .common import EXIT_OK, analysis, load

log = logging.getLogger(__name__)


def _eig_text(ev) -> list[str]:
    if ev is None:
        return ["Eigenvalues of F: not computed (formation too large)."]
    ev = list(ev)
    re_min = min(e.real for e in ev)
    head = (f"Eigenvalues of F = L + B ({len(ev)}; smallest real part {re_min:.3g}; "
            + ("all have positive real part, F is invertible" if re_min > 1e-12 else
               "one is 0, F is singular") + "):")

    def one(e):
        return f"{e.real:.4g}" if abs(e.imag) < 1e-12 else f"{e.real:.4g}{e.imag:+.4g}j"
    # Repeated eigenvalues (trees, chains: all 1) are listed once with their count.
    groups: list[list] = []
    for e in ev:
        txt = one(e)
        if groups and groups[-1][0] == txt:
            groups[-1][1] += 1
        else:
            groups.append([txt, 1])
    items = [t if n == 1 else f"{t} (x{n})" for t, n in groups]
    if len(items) <= 30:
        return [head, "  " + ", ".join(items)]
    return [head, "  " + ", ".join(items[:10]) + f", ... ({len(items) - 20} more) ..., " + ", ".join(items[-10:])]


def _design_lines(sc) -> list[str]:
    p = sc.preset
    graph = "adjacency matrix A" if p.graph.A is not None else f"edge list ({len(p.graph.edges or [])} edges)"
    pinned = [i + 1 for i, b in enumerate(sc.B) if b > 0]
    pins = ", ".join(f"R{i}" for i in pinned[:10]) + (" ..." if len(pinned) > 10 else "")
    return [
        f"Preset: {p.name}",
        f"  {sc.M} followers, graph given as {graph}; the leader pins {pins or 'nobody'}",
        f"  leader: v_L = {sc.v_L:g} m/s, omega_L = {sc.omega_L:g} rad/s; "
        f"duration {sc.duration:g} s = {sc.steps} steps of T = {sc.T:g} s",
        f"  MPC: N = {sc.N}, N_u = {sc.Nu}, Q = {sc.Q:g}, R = {sc.R:g}, alpha = {sc.alpha:g}",
        f"  coordination: '{sc.scheme}'" + (f" (up to {sc.max_rounds} rounds, tolerance {sc.coord_tol:g})"
                                            if sc.scheme == "exchange" else "")
        + f"; QP solver: {sc.method}",
        f"  limits: v in [{sc.v_min:g}, {sc.v_max:g}] m/s, |omega| <= {sc.omega_max:g} rad/s, "
        f"|du2| <= {sc.dv_max:g} m/s, |domega| <= {sc.domega_max:g} rad/s per step, |e| <= {sc.e_max:g}",
    ] + ([] if sc.safety is None else [
        f"  bodies: radius {sc.safety.radius:g} m, {len(sc.safety.radii)} obstacles, followers "
        + ("avoid contacts" if sc.safety.avoid else "do not avoid")]) + _network_line(sc)


def _network_line(sc) -> list[str]:
    """The design's network section in one line (none with a perfect network)."""
    n = sc.network
    if n is None:
        return []
    rng = "unlimited" if n.range is None else f"{n.range:g} m"
    return [f"  network: loss {n.loss:g}, burst {n.burst:g}, delay {n.delay} periods, range {rng}, seed {n.seed}"]


def _analysis(sc):
    from core.analysis import analyze
    return analyze(sc)


def _timeline_lines(sc) -> list[str]:
    """A changing scenario's notes (rounded times, changes after the end) and its phases, predicted."""
    tl = sc.timeline
    if tl is None:
        return []
    from core.timeline import phase_analysis, phase_lines
    out = ["", "Over time (leader schedule and events; docs/SCENARIO.md):"]
    out += [f"  note: {n}" for n in tl.notes]
    return out + phase_lines(phase_analysis(sc))


def cmd_check(args) -> int:
    """`check PRESET`: print the design and what to expect (the analysis); returns the exit code."""
    t0 = time.perf_counter()
    sc = load(args.preset)
    an = analysis(sc)
    log.debug("%s: read and analysed in %.2f s", args.preset, time.perf_counter() - t0)
    out = [f"{args.preset}: valid preset.", *_design_lines(sc), "", "What to expect:"]
    out += [f"  - {s}" for s in an.sentences(sc.scheme)]
    out += _timeline_lines(sc)
    out += ["", *_eig_text(an.f_eigenvalues)]
    print("\n".join(out))
    return EXIT_OK
