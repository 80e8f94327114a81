"""Formation Designer's command line: main (the console script), the parser, one module per command,
the progress bar and the log's set-up.

    formation-designer run PRESET [--out DIR] [--solver gpnn|exact] [--duration S] [--force]
                           [--html] [--gif] [--mp4] [--fps F] [--size WxH] [--format png|svg|pdf] [--paper-figures]
    formation-designer check PRESET
    formation-designer serve [PRESET] [--host H] [--port P] [--processes K | --lecture] [--class-db PATH]
    (also: formation-designer, no arguments)
    formation-designer bench [--json FILE] [--quick]
    formation-designer bench --classroom N[,N...] [--processes K] [--seconds S]
    formation-designer sweep SPEC.json --out DIR [--scheduler ADDRESS] [--workers N] [--force] [--keep-runs]
    formation-designer lesson check LESSON.json   (or a bundled lesson's name; docs/LESSONS.md)

Exit codes: 0 success, 2 bad input (a message on stderr names the problem; nothing is written),
1 an unexpected internal error, 130 interrupted.
"""
from __future__ import annotations

import os
import sys

from app.logs import setup as setup_logging

from .bench import cmd_bench
from .check import cmd_check
from .common import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, PROG, BadInput
from .parser import DEFAULT_HOST, DEFAULT_PORT, build_parser
from .run import cmd_run
from .serve import cmd_serve
from .sweep import cmd_sweep

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """The formation-designer command (argv defaults to sys.argv[1:]); returns the exit code (EXIT_*)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "bench":       # everything after 'bench' belongs to app.bench
            return cmd_bench(argv[1:])
        args = build_parser().parse_args(argv)
        setup_logging(verbose=args.verbose, quiet=args.quiet)
        if args.command is None:
            return cmd_serve(None, DEFAULT_HOST, DEFAULT_PORT, None)
        if args.command == "run":
            return cmd_run(args)
        if args.command == "check":
            return cmd_check(args)
        if args.command == "serve":
            return cmd_serve(args.preset, args.host, args.port, args.processes, args.lecture, args.class_db)
        if args.command == "sweep":
            return cmd_sweep(args)
        if args.command == "lesson":
            from app.lessons.checking import run as cmd_lesson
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
