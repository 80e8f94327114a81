"""Formation Designer's command line.

    formation-designer run PRESET [--out DIR] [--solver gpnn|exact] [--duration S] [--force]
                           [--html] [--gif] [--mp4] [--fps F] [--size WxH] [--format png|svg|pdf] [--paper-figures]
    formation-designer check PRESET
    formation-designer serve [PRESET] [--host H] [--port P] [--processes K | --lecture]   (also: formation-designer,
    no arguments)
    formation-designer bench [--json FILE] [--quick]
    formation-designer bench --classroom N[,N...] [--processes K] [--seconds S]
    formation-designer sweep SPEC.json --out DIR [--scheduler ADDRESS] [--workers N] [--force] [--keep-runs]
    formation-designer lesson check LESSON.json   (or a bundled lesson's name; docs/LESSONS.md)

Exit codes: 0 success, 2 bad input (a message on stderr names the problem; nothing is written),
1 an unexpected internal error, 130 interrupted.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from core.metrics import deviation_text, network_text, safety_text
from core.preset import PresetError

from . import share
from .arg_types import number, whole

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
# Result arrays + CSV grow with robots x steps; beyond this a run would need gigabytes.
MAX_ROBOT_STEPS = 20_000_000

PROG = "formation-designer"


class BadInput(Exception):
    """Bad input from the user: each line is printed on stderr, exit code 2."""

    def __init__(self, *lines: str):
        self.lines = [ln for ln in lines if ln]
        super().__init__("\n".join(self.lines))


# ---------------------------------------------------------------- argument parsing

class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: usage + message, exit 2 (no traceback)
        """Print a message to stderr and return the exit code 2 (bad input)."""
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


_duration = number("a number of seconds")


_port = whole("a port number", 0, 65535)


_processes = whole("a number of processes", 1, 64)


def default_processes() -> int:
    """serve's default number of processes: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:      # not Linux
        return max(1, os.cpu_count() or 1)


def build_parser() -> argparse.ArgumentParser:
    """The parser of the run, check and serve commands (bench's arguments are app.bench's)."""
    p = _Parser(prog=PROG, description="Design and simulate leader-follower formations of unicycle robots "
                "(distributed NMPC with a GPNN QP solver, Xiao & Chen 2019). Without a command: the browser "
                "interface.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    r = sub.add_parser("run", help="simulate a preset and write summary, trajectory and figures",
                       description="Simulate a preset; write summary.json, trajectory.csv and PNG figures.")
    r.add_argument("preset", metavar="PRESET", help="preset JSON file")
    r.add_argument("--out", metavar="DIR", help="output folder (default: ./out/<preset file name>)")
    r.add_argument("--solver", choices=("gpnn", "exact"), help="QP solver (default: the preset's)")
    r.add_argument("--duration", type=_duration, metavar="S", help="simulated time in s (default: the preset's)")
    r.add_argument("--force", action="store_true", help="overwrite files of an earlier run in the output folder")
    share.add_arguments(r)      # --html, --gif, --mp4, --fps, --size, --format, --paper-figures

    c = sub.add_parser("check", help="validate a preset and explain the design",
                       description="Validate a preset and explain what the design will do.")
    c.add_argument("preset", metavar="PRESET", help="preset JSON file")

    s = sub.add_parser("serve", help="start the browser interface",
                       description="Start the browser interface (optionally with a preset loaded).")
    s.add_argument("preset", metavar="PRESET", nargs="?", help="preset JSON file to open")
    s.add_argument("--host", default=DEFAULT_HOST, help=f"address to listen on (default {DEFAULT_HOST})")
    s.add_argument("--port", type=_port, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT})")
    s.add_argument("--lecture", action="store_true",
                   help="lecture mode: one shared design and run drawn for every tab; the printed lecturer URL "
                        "controls it, students watch and can fork their own copy (served on the next port)")
    s.add_argument("--processes", type=_processes, default=None, metavar="K",
                   help="designer processes sharing the port, each with its own sessions and core (default: the "
                        f"cores, {default_processes()} here; 1: one process)")

    b = sub.add_parser("bench", help="benchmark the solvers", add_help=False,
                       description="Benchmark (arguments are passed to app.bench).")
    b.add_argument("args", nargs=argparse.REMAINDER)

    from .sweep_cli import add_parser as add_sweep
    add_sweep(sub)
    from .lessons.checking import add_parser as add_lesson
    add_lesson(sub)
    return p


# ---------------------------------------------------------------- shared helpers

def _load(path: str):
    """Read + validate a preset; raise BadInput naming the file and each bad field."""
    from core.preset import read_preset
    from core.scenario import Scenario
    p = Path(path)
    if p.exists() and not p.is_dir() and not p.is_file():
        raise BadInput(f"{path}: not a regular file (a device or pipe cannot be a preset)")
    try:
        preset = read_preset(path)
        return Scenario.from_preset(preset)
    except PresetError as e:
        raise BadInput(f"{path}: invalid preset", *(f"  {ln}" for ln in e.errors)) from None
    except OSError as e:
        raise BadInput(f"{path}: cannot be read ({e.strerror or e})") from None


def _check_size(sc, where: str) -> None:
    work = sc.M * sc.steps
    if work > MAX_ROBOT_STEPS:
        raise BadInput(f"{where}: {sc.M} followers x {sc.steps} steps = {work} robot-steps is more than the "
                       f"limit of {MAX_ROBOT_STEPS} for one command-line run (the results would need "
                       "gigabytes); shorten the duration")


def _fmt(x, spec=".3g", unit="") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:{spec}}{unit}"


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


# ---------------------------------------------------------------- check

def cmd_check(args) -> int:
    """`check PRESET`: print the design and what to expect (the analysis); returns the exit code."""
    sc = _load(args.preset)
    an = _analysis(sc)
    out = [f"{args.preset}: valid preset.", *_design_lines(sc), "", "What to expect:"]
    out += [f"  - {s}" for s in an.sentences(sc.scheme)]
    out += _timeline_lines(sc)
    out += ["", *_eig_text(an.f_eigenvalues)]
    print("\n".join(out))
    return EXIT_OK


# ---------------------------------------------------------------- run

def _output_files(args=None, links: bool = False) -> list[str]:
    """The files a run writes: with args, in its figure format and with its sharing options; links.csv and
    messages.csv with an imperfect network."""
    from .figures import FIGURE_NAMES, figure_names
    from .outputs import LINKS_NAME, MESSAGES_NAME, SUMMARY_NAME, TRAJECTORY_NAME
    extra = [LINKS_NAME, MESSAGES_NAME] if links else []
    if args is None:
        return [SUMMARY_NAME, TRAJECTORY_NAME, *FIGURE_NAMES, *extra]
    return [SUMMARY_NAME, TRAJECTORY_NAME, *figure_names(args.format), *share.file_names(args), *extra]


def _check_out_dir(out: Path, force: bool, args=None) -> None:
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out: {out} exists and is not a folder")
    anc = out
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise BadInput(f"--out: cannot create {out}: {anc} is not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise BadInput(f"--out: cannot write into {anc} (permission denied)")
    if out.is_dir() and not force:
        existing = [n for n in _output_files(args, links=True) if (out / n).exists()]
        if existing:
            raise BadInput(f"--out: the folder {out} already holds the results of a run "
                           f"({', '.join(existing)}); nothing was overwritten. Use --force to overwrite, "
                           "or choose another folder with --out.")


def _progress(total: int, label: str, unit: str = "step"):
    from tqdm import tqdm
    tty = sys.stderr.isatty()
    try:
        size = os.get_terminal_size(sys.stderr.fileno()) if tty else None
    except (OSError, ValueError):
        size = None
    known = size is not None and size.columns > 0 and size.lines > 0
    # A terminal that reports no size (some ptys, CI) would get no bar at all: assume 80 x 24 there.
    bar = tqdm(total=total, desc=label, unit=unit, file=sys.stderr, dynamic_ncols=known,
               ncols=None if known else 80, nrows=None if known else 24, disable=not tty, leave=True,
               mininterval=0.2)

    def cb(k, steps):
        bar.update(k - bar.n)
    return bar, cb


def _human_summary(s: dict, sc, sentences: list[str], out: Path, files: list[str]) -> str:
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


def cmd_run(args) -> int:
    """`run PRESET`: simulate; write summary.json, trajectory.csv and the figures to --out; returns the exit code."""
    sc = _load(args.preset)
    changes = {}
    if args.duration is not None:
        changes["duration"] = args.duration
    if args.solver is not None:
        changes["solver"] = {"method": args.solver}
    if changes:
        try:
            sc = sc.with_preset_changes(**changes)
        except PresetError as e:
            lines = [("--duration" + ln[len("duration"):]) if ln.startswith("duration") else ln for ln in e.errors]
            raise BadInput(*lines) from None
    _check_size(sc, "--duration" if args.duration is not None else f"{args.preset}: duration")
    problem = share.frame_problem(args, sc.duration)
    if problem:
        raise BadInput(problem)
    out = Path(args.out) if args.out else Path("out") / Path(args.preset).stem
    _check_out_dir(out, args.force, args)

    # Validated: from here on, bad designs are simulated and explained, not rejected.
    from core.metrics import summarize
    from core.simulate import Simulation

    from . import figures, outputs
    an = _analysis(sc)
    bar, cb = _progress(sc.steps, Path(args.preset).stem)
    try:
        result = Simulation(sc).run(progress=cb)
    finally:
        bar.close()
    summary = summarize(result, an)

    _check_out_dir(out, args.force, args)     # the folder may have appeared while we simulated
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BadInput(f"--out: cannot create the folder {out} ({e.strerror or e})") from None
    if sys.stderr.isatty():
        print(f"Writing the results to {out} ...", file=sys.stderr, flush=True)
    try:
        outputs.write_summary(out / outputs.SUMMARY_NAME, summary)
        outputs.write_trajectory(out / outputs.TRAJECTORY_NAME, result)
        links = outputs.write_links(out / outputs.LINKS_NAME, result)
        for name, png in figures.all_figures(result, args.format).items():
            outputs.write_file(out / name, png)
        took = share.write(args, result, out)
    except OSError as e:     # disk full, folder removed or made read-only meanwhile: not a bug
        print(f"{PROG}: cannot write the results to {out}: {e.strerror or e}"
              + (f" ({e.filename})" if e.filename else "") + ". Files already written are complete.",
              file=sys.stderr)
        return EXIT_INTERNAL
    print(_human_summary(outputs.json_safe(summary), sc, an.sentences(sc.scheme), out, _output_files(args, links)))
    print(share.report(took, out), end="")
    return EXIT_OK


# ---------------------------------------------------------------- serve, bench

def cmd_serve(preset: str | None, host: str, port: int, processes: int | None = None, lecture: bool = False) -> int:
    """`serve [PRESET]`: the browser interface on host:port (in processes processes, default: the cores; one for
    a lecture) until stopped; returns the exit code."""
    if lecture and processes not in (None, 1):
        raise BadInput(f"--processes: a lecture is one shared run in one process; got --processes {processes} "
                       "with --lecture (drop one of them)")
    if preset is not None:
        _load(preset)                  # bad input is reported before the server starts
    try:
        from . import gui
    except ImportError as e:
        print(f"{PROG}: the browser interface is not available ({e})", file=sys.stderr)
        return EXIT_INTERNAL
    try:
        rc = gui.serve(preset, host=host, port=port, lecture=lecture,
                       processes=1 if lecture else (default_processes() if processes is None else processes))
    except PresetError as e:           # e.g. more robots than the browser interface takes
        raise BadInput(f"{preset or 'the default preset'}: cannot be opened in the browser interface",
                       *(f"  {ln}" for ln in e.errors)) from None
    except OSError as e:               # address not available, permission denied for a low port, ...
        raise BadInput(f"--host/--port: cannot listen on {host}:{port} ({e.strerror or e})") from None
    if not isinstance(rc, int):        # a server that ran until stopped, and everything it started has ended:
        sys.stdout.flush()             # leave now, without the interpreter's shutdown of the loaded engine
        sys.stderr.flush()             # (1-2 s on a loaded machine; all gone within 2 s of Ctrl-C, issue 25)
        os._exit(EXIT_OK)
    return rc


def cmd_bench(argv: list[str]) -> int:
    """`bench ...`: app.bench.main with the arguments after 'bench'; returns the exit code."""
    try:
        from . import bench
    except ImportError as e:
        print(f"{PROG}: the benchmark is not available ({e})", file=sys.stderr)
        return EXIT_INTERNAL
    rc = bench.main(list(argv))
    return rc if isinstance(rc, int) else EXIT_OK


# ---------------------------------------------------------------- main

def main(argv: list[str] | None = None) -> int:
    """The formation-designer command (argv defaults to sys.argv[1:]); returns the exit code (EXIT_*)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "bench":       # everything after 'bench' belongs to app.bench
            return cmd_bench(argv[1:])
        args = build_parser().parse_args(argv)
        if args.command is None:
            return cmd_serve(None, DEFAULT_HOST, DEFAULT_PORT, None)
        if args.command == "run":
            return cmd_run(args)
        if args.command == "check":
            return cmd_check(args)
        if args.command == "serve":
            return cmd_serve(args.preset, args.host, args.port, args.processes, args.lecture)
        if args.command == "sweep":
            from .sweep_cli import cmd_sweep
            return cmd_sweep(args, BadInput)
        if args.command == "lesson":
            from .lessons.checking import run as cmd_lesson
            return cmd_lesson(args)
        return EXIT_BAD_INPUT
    except BadInput as e:
        for ln in e.lines:
            print(f"{PROG}: {ln}" if not ln.startswith("  ") else ln, file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"\n{PROG}: interrupted.", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK
    except Exception as e:  # noqa: BLE001 - never show a traceback; say it is a bug instead
        if os.environ.get("FORMATION_DESIGNER_DEBUG"):
            raise
        print(f"{PROG}: internal error ({type(e).__name__}: {e}). This is a bug, not a problem with your "
              "input; set FORMATION_DESIGNER_DEBUG=1 to see the details.", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
