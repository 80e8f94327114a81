"""The command line's parser: run, check, serve, bench and sweep, and the options every command takes."""
from __future__ import annotations

import argparse
import os
import sys

from app.arg_types import number, whole
from app.logs import add_arguments as add_log_arguments
from app.outputs import share

from .common import EXIT_BAD_INPUT, PROG
from .sweep import add_parser as add_sweep

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
DEFAULT_CLASS_DB = "formation-class.sqlite"        # app.lessons.progress_store.DEFAULT_NAME, in the current folder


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
    """The parser of the run, check, serve and sweep commands (bench's arguments are app.bench's)."""
    p = _Parser(prog=PROG, description="Design and simulate leader-follower formations of unicycle robots "
                "(distributed NMPC with a GPNN QP solver, Xiao & Chen 2019). Without a command: the browser "
                "interface.")
    add_log_arguments(p)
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
    s.add_argument("--class-db", default=DEFAULT_CLASS_DB, metavar="PATH",
                   help="the SQLite file that keeps the students' lesson progress for the lecturer's Class view "
                        f"(default ./{DEFAULT_CLASS_DB}, created on the first lesson started)")

    b = sub.add_parser("bench", help="benchmark the solvers", add_help=False,
                       description="Benchmark (arguments are passed to app.bench).")
    b.add_argument("args", nargs=argparse.REMAINDER)

    add_sweep(sub)
    from app.lessons.checking import add_parser as add_lesson
    add_lesson(sub)
    for name, command in sub.choices.items():
        if name != "bench":                 # bench's own parser (app.bench) has the flags
            add_log_arguments(command, in_subcommand=True)
    return p
