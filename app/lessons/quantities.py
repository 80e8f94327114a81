"""The quantities a lesson's check may name: what each means, its unit, its kind and where it comes from.

'design' quantities come from the preset and core.analysis (no simulation); 'run' quantities from a
simulation of the design (core.metrics.summarize). Kinds: 'number', 'count' (whole number), 'bool',
'text', 'list' (of follower numbers, 1-based).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Quantity:
    """One named quantity: its kind, unit ('' when none), whether a run is needed, and its meaning."""
    kind: str
    unit: str
    run: bool
    meaning: str


QUANTITIES: dict[str, Quantity] = {
    "spanning_tree": Quantity("bool", "", False, "the leader reaches every follower along the graph's "
                              "arrows (Lemma 1: F is invertible)"),
    "unreachable": Quantity("list", "", False, "the followers (1-based) the leader cannot reach"),
    "rho": Quantity("number", "", False, "spectral radius of the linearised heading loop under the chosen "
                    "scheme and weights (< 1: the headings converge; >= 1: the distributed loop does not)"),
    "scheme": Quantity("text", "", False, "how neighbours' plans are used: 'exchange', 'hold' or 'drop'"),
    "N": Quantity("count", "steps", False, "prediction horizon N"),
    "N_u": Quantity("count", "steps", False, "control horizon N_u"),
    "Q": Quantity("number", "", False, "error weight Q (times identity)"),
    "R": Quantity("number", "", False, "increment weight R (times identity)"),
    "followers": Quantity("count", "", False, "number of followers M"),
    "converged": Quantity("bool", "", True, "the run converged: not diverged, no limit violated, final "
                          "errors, shape and centroid errors below 1e-2 (summary.json 'converged')"),
    "settling_time": Quantity("number", "s", True, "first time after which the largest consensus error stays "
                              "below 1e-2 (a run that never settles counts as infinitely long)"),
    "final_shape_error": Quantity("number", "m", True, "shape error max_ij |(p_i - p_j) - (P_i - P_j)|_inf at "
                                  "the last sample"),
    "new_contacts": Quantity("count", "", True, "robot pairs and robot-obstacle pairs whose contact begins "
                             "after t = 0"),
    "time_without_spanning_tree": Quantity("number", "s", True, "time during the run in which the graph in "
                                           "force (events, links in range and delivering) has no spanning tree"),
    "cut_off": Quantity("bool", "", True, "some follower is cut off from the leader at the end of the run"),
}

# comparison -> the kinds it applies to
OPS: dict[str, tuple[str, ...]] = {
    "==": ("number", "count", "bool", "text", "list"),
    "!=": ("number", "count", "bool", "text", "list"),
    "<": ("number", "count"), "<=": ("number", "count"), ">": ("number", "count"), ">=": ("number", "count"),
    "in": ("number", "count", "text"),          # value: a list of allowed values
    "contains": ("list",),                      # value: one follower number
}


def value_problem(kind: str, op: str, value) -> str | None:
    """What is wrong with comparing a quantity of this kind by op with value, or None."""
    def number(x) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    def whole(x) -> bool:
        return number(x) and float(x) == int(x)
    one = {"number": number, "count": whole, "bool": lambda x: isinstance(x, bool),
           "text": lambda x: isinstance(x, str), "list": lambda x: isinstance(x, list) and all(whole(e) for e in x)}
    if op == "in":
        ok = isinstance(value, list) and len(value) > 0 and all(one[kind](x) for x in value)
        return None if ok else f"'in' needs a non-empty list of {kind} values"
    if op == "contains":
        return None if whole(value) else "'contains' needs one follower number"
    return None if one[kind](value) else f"expected a {kind} value, got {value!r}"


def compare(actual, op: str, value) -> bool:
    """Whether actual op value holds; None (e.g. a run that never settles) compares as +infinity."""
    if actual is None:
        actual = float("inf")
    if op == "==":
        return bool(actual == value)
    if op == "!=":
        return bool(actual != value)
    if op == "in":
        return actual in value
    if op == "contains":
        return value in actual
    return bool({"<": actual < value, "<=": actual <= value, ">": actual > value, ">=": actual >= value}[op])
