"""What every command shares: the exit codes, bad input (BadInput: lines for stderr, exit 2), reading a preset
the user named, its analysis and the numbers' format."""
from __future__ import annotations

import math
from pathlib import Path

from core.preset import PresetError

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

PROG = "formation-designer"


class BadInput(Exception):
    """Bad input from the user: each line is printed on stderr, exit code 2."""

    def __init__(self, *lines: str):
        self.lines = [ln for ln in lines if ln]
        super().__init__("\n".join(self.lines))


def load(path: str):
    """Read + validate a preset; raise BadInput naming the file and each bad field."""
    from core.preset_io import read_preset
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


def fmt(x, spec=".3g", unit="") -> str:
    """x in format spec with unit; 'n/a' for None and non-finite numbers."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:{spec}}{unit}"


def analysis(sc):
    """core.analysis.analyze(sc), imported when a command needs it."""
    from core.analysis import analyze
    return analyze(sc)
