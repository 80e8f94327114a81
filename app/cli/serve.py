"""`formation-designer serve [PRESET]` (and the bare command): the browser interface until stopped."""
from __future__ import annotations

import os
import sys

from core.preset import PresetError

from .common import EXIT_INTERNAL, EXIT_OK, PROG, BadInput, load
from .parser import DEFAULT_CLASS_DB, default_processes


def cmd_serve(preset: str | None, host: str, port: int, processes: int | None = None, lecture: bool = False,
              class_db: str = DEFAULT_CLASS_DB) -> int:
    """`serve [PRESET]`: the browser interface on host:port (in processes processes, default: the cores; one for
    a lecture) until stopped, the students' lesson progress kept in the SQLite file class_db; returns the exit
    code."""
    if lecture and processes not in (None, 1):
        raise BadInput(f"--processes: a lecture is one shared run in one process; got --processes {processes} "
                       "with --lecture (drop one of them)")
    if preset is not None:
        load(preset)                  # bad input is reported before the server starts
    try:
        from app import gui
    except ImportError as e:
        print(f"{PROG}: the browser interface is not available ({e})", file=sys.stderr)
        return EXIT_INTERNAL
    classroom = _classroom(class_db)
    try:
        rc = gui.serve(preset, host=host, port=port, lecture=lecture, classroom=classroom,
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


def _classroom(class_db: str):
    """The Class view's setup for the progress database at class_db (BadInput naming --class-db if it cannot
    be used there)."""
    from pathlib import Path

    from app.lessons.class_access import ClassSetup
    from app.lessons.progress_store import ProgressStore, StoreError
    if not str(class_db).strip():
        raise BadInput("--class-db: an empty path; give the SQLite file that keeps the class's progress")
    path = Path(class_db).expanduser().absolute()
    try:
        ProgressStore(path).check()
    except StoreError as e:
        raise BadInput(f"--class-db: {e}") from None
    return ClassSetup(path)
