"""The log of the command line, the server and the classroom tools: one `logging` logger per module (named
after it, under "app" and "core"), on stderr, set up once by the command line's --verbose / --quiet.

What the user must read (the URL to open, a run's result, the tables) is printed on stdout, not logged.
Levels: --quiet WARNING (problems only), default INFO (what is going on), --verbose DEBUG (details).
"""
from __future__ import annotations

import argparse
import logging
import os
import sys

ENV = "FORMATION_DESIGNER_LOG"      # the level set up here, for processes started by this one (serve -processes)
FORMAT = "%(name)s: %(message)s"
VERBOSE_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def add_arguments(p: argparse.ArgumentParser, *, in_subcommand: bool = False) -> None:
    """Add -v/--verbose and -q/--quiet to a parser. in_subcommand: the values default to the main parser's
    (argparse.SUPPRESS), so that `formation-designer -q run X` and `formation-designer run X -q` both work."""
    default = argparse.SUPPRESS if in_subcommand else False
    g = p.add_mutually_exclusive_group()
    g.add_argument("-v", "--verbose", action="store_true", default=default,
                   help="log details too (debug level) on stderr")
    g.add_argument("-q", "--quiet", action="store_true", default=default,
                   help="log only problems on stderr; results and the URL to open still go to stdout")


def level(verbose: bool = False, quiet: bool = False) -> int:
    """The logging level the flags ask for (quiet wins over verbose)."""
    return logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO


class _Stderr(logging.StreamHandler):
    """A handler on sys.stderr as it is when a record is written, not when the handler was made: a server
    thread that logs after its caller swapped stderr back (a test's captured stream, closed since) still
    writes to a live stream."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def setup(verbose: bool = False, quiet: bool = False, stream=None) -> int:
    """Send the "app" and "core" loggers to stream (default: stderr, as it is at each record) at the flags'
    level, replacing an earlier set-up of this function; returns the level. Third-party loggers are left
    alone (their WARNINGs still reach stderr through logging's last resort)."""
    lvl = level(verbose, quiet)
    handler = _Stderr() if stream is None else logging.StreamHandler(stream)
    handler.setFormatter(logging.Formatter(VERBOSE_FORMAT if verbose else FORMAT, datefmt="%H:%M:%S"))
    handler.set_name("formation-designer")
    for name in ("app", "core"):
        log = logging.getLogger(name)
        for h in [h for h in log.handlers if h.get_name() == "formation-designer"]:
            log.removeHandler(h)
        log.addHandler(handler)
        log.setLevel(lvl)
        log.propagate = False
    os.environ[ENV] = logging.getLevelName(lvl)
    return lvl


def setup_like_parent() -> None:
    """In a process started by one that called setup (a designer process of serve --processes K): the same
    level (verbose when it was DEBUG), on this process's stderr; nothing when the parent set nothing up."""
    name = os.environ.get(ENV)
    if name in ("DEBUG", "INFO", "WARNING"):
        setup(verbose=name == "DEBUG", quiet=name == "WARNING")
