"""`formation-designer bench ...`: the arguments after 'bench' go to app.bench (imported when asked for)."""
from __future__ import annotations

import sys

from .common import EXIT_INTERNAL, EXIT_OK, PROG


def cmd_bench(argv: list[str]) -> int:
    """`bench ...`: app.bench.main with the arguments after 'bench'; returns the exit code."""
    try:
        from app import bench
    except ImportError as e:
        print(f"{PROG}: the benchmark is not available ({e})", file=sys.stderr)
        return EXIT_INTERNAL
    rc = bench.main(list(argv))
    return rc if isinstance(rc, int) else EXIT_OK
