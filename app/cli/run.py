"""`formation-designer run PRESET`: simulate; write summary.json, trajectory.csv, the figures and what the
sharing options ask for into --out; print the result."""
from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

from app.outputs import share
from core.preset import PresetError

from .common import EXIT_INTERNAL, EXIT_OK, PROG, BadInput, analysis, load
from .progress import progress_bar
from .summary import human_summary

log = logging.getLogger(__name__)

# Result arrays + CSV grow with robots x steps; beyond this a run would need gigabytes.
MAX_ROBOT_STEPS = 20_000_000


def _check_size(sc, where: str) -> None:
    work = sc.M * sc.steps
    if work > MAX_ROBOT_STEPS:
        raise BadInput(f"{where}: {sc.M} followers x {sc.steps} steps = {work} robot-steps is more than the "
                       f"limit of {MAX_ROBOT_STEPS} for one command-line run (the results would need "
                       "gigabytes); shorten the duration")


def _output_files(args=None, links: bool = False) -> list[str]:
    """The files a run writes: with args, in its figure format and with its sharing options; links.csv and
    messages.csv with an imperfect network."""
    from app.outputs.figures import FIGURE_NAMES, figure_names
    from app.outputs.files import LINKS_NAME, MESSAGES_NAME, SUMMARY_NAME, TRAJECTORY_NAME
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


def _scenario(args):
    """The preset of `run`, with --duration and --solver applied and its size checked; BadInput otherwise."""
    sc = load(args.preset)
    changes: dict = {}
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
    return sc


def cmd_run(args) -> int:
    """`run PRESET`: simulate; write summary.json, trajectory.csv and the figures to --out; returns the exit code."""
    sc = _scenario(args)
    problem = share.frame_problem(args, sc.duration)
    if problem:
        raise BadInput(problem)
    out = Path(args.out) if args.out else Path("out") / Path(args.preset).stem
    _check_out_dir(out, args.force, args)

    # Validated: from here on, bad designs are simulated and explained, not rejected.
    from app.outputs import files as outputs
    from core.metrics import summarize
    from core.simulate import Simulation
    an = analysis(sc)
    log.debug("simulating %s: %d followers, %d steps of %g s, solver %s", sc.preset.name, sc.M, sc.steps, sc.T,
              sc.method)
    bar, cb = progress_bar(sc.steps, Path(args.preset).stem)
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
    # a terminal is told what takes the time after the bar; a pipe or file only with --verbose
    log.log(logging.INFO if sys.stderr.isatty() else logging.DEBUG, "Writing the results to %s ...", out)
    try:
        links, took = _write(args, out, summary, result)
    except OSError as e:     # disk full, folder removed or made read-only meanwhile: not a bug
        print(f"{PROG}: cannot write the results to {out}: {e.strerror or e}"
              + (f" ({e.filename})" if e.filename else "") + ". Files already written are complete.",
              file=sys.stderr)
        return EXIT_INTERNAL
    print(human_summary(outputs.json_safe(summary), sc, an.sentences(sc.scheme), out, _output_files(args, links)))
    print(share.report(took, out), end="")
    return EXIT_OK


def _write(args, out: Path, summary: dict, result) -> tuple[bool, dict[str, float]]:
    """Write a run's files into out: (whether links.csv and messages.csv were written, share.write's times)."""
    from app.outputs import figures
    from app.outputs import files as outputs
    outputs.write_summary(out / outputs.SUMMARY_NAME, summary)
    outputs.write_trajectory(out / outputs.TRAJECTORY_NAME, result)
    links = outputs.write_links(out / outputs.LINKS_NAME, result)
    for name, png in figures.all_figures(result, args.format).items():
        outputs.write_file(out / name, png)
    took = share.write(args, result, out)
    for p in sorted(out.iterdir()):
        log.debug("wrote %s (%d bytes)", p, p.stat().st_size)
    return links, took
