"""The command line's argument types: each parses one option's text or raises argparse.ArgumentTypeError
with what was wrong, which argparse prints after the option's name (exit 2)."""
from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def number(what: str, lo: float = 0.0, hi: float = math.inf, *, above_lo: bool = True,
           rule: str | None = None) -> Callable[[str], float]:
    """A finite number x with lo < x <= hi (lo <= x if not above_lo). what: "a number of seconds";
    rule: how to say the range (default "> lo")."""
    rule = rule or (f"> {lo:g}" if above_lo else f">= {lo:g}")

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not {what}") from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"'{text}' must be a finite number, {what} {rule}")
        if not (lo < x if above_lo else lo <= x) or x > hi:
            raise argparse.ArgumentTypeError(f"'{text}' must be {what} {rule}")
        return x
    parse.__name__ = what.split()[-1]          # argparse names the type in its own messages
    return parse


def whole(what: str, lo: int, hi: int) -> Callable[[str], int]:
    """An integer from lo to hi; what: "a port number"."""
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not {what}") from None
        if not lo <= n <= hi:
            raise argparse.ArgumentTypeError(f"{n} is not {what} from {lo} to {hi}")
        return n
    parse.__name__ = what.split()[-1]
    return parse


def whole_list(what: str, lo: int, hi: int) -> Callable[[str], list[int]]:
    """A comma-separated list of integers from lo to hi, such as 1,5,10; what: "session counts"."""
    def parse(text: str) -> list[int]:
        try:
            ns = [int(x) for x in text.split(",") if x.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a list of {what} such as 1,5,10") from None
        if not ns or not all(lo <= n <= hi for n in ns):
            raise argparse.ArgumentTypeError(f"'{text}': give {what} from {lo} to {hi}")
        return ns
    parse.__name__ = what.split()[-1]
    return parse
