"""JSON preset schema (pydantic v2): what a user designs, and what makes it valid.

Units: metres, radians, seconds. Followers are numbered 1..M (R1..RM) in messages and edge lists.
Parsing text, reading and writing files: core.preset_io.
"""
from __future__ import annotations

import json
import math
from typing import Annotated, Literal, Optional

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    FailFast,
    Field,
    Strict,
    StrictBool,
    field_validator,
    model_validator,
)

from .limits import MAX_FOLLOWERS, MAX_STEPS
from .topo import order_errors

SCHEMA_VERSION = 1
MAX_ERRORS = 30         # error lines reported at most (a 1000 x 1000 matrix of junk gives one line each)


class PresetError(ValueError):
    """A preset that cannot be used; ``errors`` lists 'field.path: problem' lines."""

    def __init__(self, errors: list[str]):
        self.errors = list(errors)
        super().__init__("; ".join(self.errors))


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=False)


def _not_a_number(v) -> str | None:
    if isinstance(v, bool):
        return f"expected a number, got {str(v).lower()} (true/false is not a number)"
    if isinstance(v, (str, bytes)):
        return f"expected a number, got the text {str(v)[:40]!r} (write numbers without quotes)"
    return None


def _number_only(v):
    msg = _not_a_number(v)
    if msg:
        raise ValueError(msg)
    return v


# Lax mode would read true as 1 and "0.1" as 0.1; in a preset those are mistakes, not numbers.
# Strict floats still take JSON integers; integers take 3.0 but not 3.5.
Num = Annotated[float, Strict()]
Int = Annotated[int, BeforeValidator(_number_only)]
# Bounds on the numbers that had none: beyond them the engine's arithmetic overflows (1e300 m, rad, weights)
# instead of reporting a divergence. 1e6 is also Simulation.RUNAWAY, where a run is stopped as diverged.
BIG = 1e6
Coord = Annotated[float, Strict(), Field(ge=-BIG, le=BIG)]
Weight = Annotated[float, Strict(), Field(le=BIG)]      # >= 0 is checked with its own message below
Pose = tuple[Coord, Coord, Coord]
Offset = tuple[Coord, Coord]


class _FailFast(FailFast):
    """pydantic's FailFast, hashable (Optional[...] hashes its arguments)."""

    def __hash__(self):
        return hash((_FailFast, self.fail_fast))


# The long lists stop at their first bad entry: millions of per-entry errors take pydantic minutes.
NumList = Annotated[list[Num], _FailFast()]
WeightList = Annotated[list[Weight], _FailFast()]


MAX_TIMELINE = 1000     # schedule entries and events at most (each change replays the ones before it)


class Twist(_Model):
    """One entry of the leader's schedule: from time t (s) on, the twist (v m/s, omega rad/s)."""
    t: Num = Field(ge=0, le=BIG, description="time from which this twist holds, s (rounded to the grid k T)")
    v: Num = Field(ge=-BIG, le=BIG, description="linear speed, m/s")
    omega: Num = Field(ge=-BIG, le=BIG, description="angular speed, rad/s")


class Leader(_Model):
    """The leader: start pose and twist (v m/s, omega rad/s), optionally changed over time by a schedule."""
    pose: Pose = Field(description="[x m, y m, theta rad]")
    v: Num = Field(ge=-BIG, le=BIG, description="linear speed, m/s")
    omega: Num = Field(ge=-BIG, le=BIG, description="angular speed, rad/s (0 violates Assumption 1)")
    schedule: Optional[Annotated[list[Twist], _FailFast()]] = Field(
        None, max_length=MAX_TIMELINE, description="[{t, v, omega}, ...]: from each t on the leader drives "
        "(v, omega) until the next entry (exact arcs); times increasing; empty: (v, omega) throughout")


EVENT_KINDS = ("formation", "edge", "pin", "fail")


class Event(_Model):
    """A change at time t (s), exactly one of: formation (new offsets of all followers, m), edge [j, i]
    with weight (a_ij: follower i receives from j, 1-based; 0 removes it), pin i with weight (b_i),
    fail i (follower i stops and sends nothing from t on)."""
    t: Num = Field(ge=0, le=BIG, description="time of the change, s (rounded to the grid k T)")
    formation: Optional[Annotated[list[Offset], _FailFast()]] = Field(
        None, max_length=MAX_FOLLOWERS, description="new slots (p_x, p_y) of all followers, m")
    edge: Optional[list[Int]] = Field(None, description="[j, i]: the weight a_ij with which follower i "
                                      "receives from j (1-based)")
    pin: Optional[Int] = Field(None, description="follower i (1-based) whose pinning weight b_i is set")
    fail: Optional[Int] = Field(None, description="follower i (1-based) that fails: stops, sends nothing")
    weight: Optional[Weight] = Field(None, description="the new a_ij (edge) or b_i (pin), >= 0; 0 removes it")

    @model_validator(mode="after")
    def _one_kind(self):
        given = [k for k in EVENT_KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of 'formation', 'edge', 'pin' and 'fail'"
                             + (f" (got {', '.join(given)})" if given else ""))
        kind = given[0]
        if kind in ("edge", "pin"):
            if self.weight is None:
                raise ValueError(f"weight: a '{kind}' event needs the new weight (>= 0; 0 removes it)")
            if self.weight < 0:
                raise ValueError(f"weight: {self.weight:g} is negative; use 0 (removed) or > 0")
        elif self.weight is not None:
            raise ValueError(f"weight: a '{kind}' event takes no weight")
        if kind == "edge" and self.edge is not None and len(self.edge) != 2:
            raise ValueError(f"edge: expected [j, i] (two follower numbers), got {len(self.edge)} numbers")
        return self

    @property
    def kind(self) -> str:
        """'formation', 'edge', 'pin' or 'fail'."""
        return next(k for k in EVENT_KINDS if getattr(self, k) is not None)


class Follower(_Model):
    """A follower: start pose and slot in the pattern (m, relative to the leader)."""
    pose: Pose = Field(description="initial [x m, y m, theta rad]")
    offset: Offset = Field(description="slot (p_x, p_y) in the pattern, m")


class Graph(_Model):
    """Who listens to whom: A (matrix) or edges (list), and the leader's pinning B."""
    A: Optional[Annotated[list[WeightList], _FailFast()]] = Field(None, description="A[i][j] >= 0: i receives from j")
    edges: Optional[Annotated[list[NumList], _FailFast()]] = Field(
        None, description="[j, i] or [j, i, w]: follower i receives from j (1-based)")
    B: WeightList = Field(description="B[i] >= 0 pins follower i to the leader")

    @model_validator(mode="after")
    def _one_form(self):
        if (self.A is None) == (self.edges is None):
            raise ValueError("give exactly one of 'A' (matrix) and 'edges' (list)")
        return self


class Mpc(_Model):
    """The NMPC: sampling period T (s), horizons N and N_u, weights Q and R, alpha, the frame."""
    T: Num = Field(0.1, gt=0, le=10.0, description="sampling period, s")
    N: Int = Field(3, ge=1, le=50, description="prediction horizon, steps")
    Nu: Int = Field(2, ge=1, le=50, description="control horizon, steps")
    Q: Num = Field(1e4, ge=1e-9, le=1e12, description="error weight (times identity)")
    R: Num = Field(10.0, ge=1e-9, le=1e12,
                   description="increment weight (times identity); larger is smoother and slower")
    alpha: Num = Field(1.0, gt=0, le=100.0, description="transform constant alpha")
    frame: Optional[Literal["world", "leader_start"]] = Field(
        None, description="coordinates of the transform (7): 'world' (default, as in the paper) or "
        "'leader_start' (relative to the leader's start: the result no longer depends on the origin)")

    @model_validator(mode="after")
    def _horizons(self):
        if self.Nu > self.N:
            raise ValueError(f"Nu ({self.Nu}) must not exceed N ({self.N}): 1 <= N_u <= N")
        return self


class Limits(_Model):
    """Bounds on v (m/s), omega (rad/s), their increments per step and the errors."""
    v_max: Num = Field(10.0, gt=0, le=1e6, description="largest speed, m/s")
    v_min: Optional[Num] = Field(None, ge=-1e6, description="smallest speed, m/s; empty: -v_max")
    omega_max: Num = Field(5.0, gt=0, le=1e6, description="largest turn rate, rad/s")
    dv_max: Num = Field(2.0, gt=0, le=1e6, description="bound on the u2 increment per step")
    domega_max: Num = Field(1.0, gt=0, le=1e6, description="bound on the omega increment per step")
    e_max: Num = Field(10.0, gt=0, le=1e6, description="bound on every consensus error")

    @model_validator(mode="after")
    def _ordered(self):
        if self.v_min is not None and not self.v_min < self.v_max:
            raise ValueError(f"v_min ({self.v_min}) must be below v_max ({self.v_max})")
        return self

    @property
    def v_lower(self) -> float:
        """The lower speed bound, m/s: v_min, or -v_max if unset."""
        return -self.v_max if self.v_min is None else self.v_min


class Coordination(_Model):
    """How neighbours' plans are used: scheme, exchange rounds and tolerance."""
    scheme: Literal["exchange", "hold", "drop"] = Field(
        "exchange", description="exchange: plans broadcast and re-solved; hold: neighbours' last inputs; "
        "drop: neighbours ignored")
    max_rounds: Int = Field(200, ge=1, le=100000, description="exchange rounds per step at most")
    tol: Num = Field(1e-10, gt=0, le=1.0, description="stop exchanging when no plan changes by more than this")
    order: Optional[Literal["jacobi", "topological", "auto"]] = Field(
        None, description="exchange: 'jacobi' (default: rounds, every robot reads the last round's plans), "
        "'topological' (acyclic graph: one pass from the leader, each robot reading this pass's plans, then the "
        "rounds check it) or 'auto' (topological where the graph is acyclic); docs/PERFORMANCE.md")


class Solver(_Model):
    """The QP solver: the GPNN or DAQP (exact), tolerance, iterations, warm start."""
    method: Literal["gpnn", "exact"] = Field("gpnn", description="gpnn: the paper's neural network; exact: DAQP")
    tol: Num = Field(1e-10, gt=0, le=1.0, description="GPNN stopping tolerance on the projection residual")
    max_iter: Int = Field(200000, ge=1, le=10_000_000, description="GPNN iterations per QP at most")
    step_budget: Optional[Int] = Field(
        None, ge=1, le=10_000_000, description="GPNN iterations of one robot's QP per step, over all exchange "
        "rounds, at most (then the QP counts as unsolved and its error bounds give way); empty: max_iter")
    warm_start: StrictBool = Field(True, description="start each GPNN from the previous step's duals")


MAX_OBSTACLES = 1000


class Obstacle(_Model):
    """A static disc in the way: centre (m) and radius (m)."""
    center: Offset = Field(description="centre [x m, y m]")
    radius: Num = Field(gt=0, le=BIG, description="radius, m")


class Safety(_Model):
    """Robot bodies and obstacles: contacts reported, and avoided by the followers (docs/SAFETY.md)."""
    radius: Num = Field(gt=0, le=BIG, description="body radius of every robot, leader included, m")
    avoid: StrictBool = Field(True, description="the followers avoid contacts (the leader keeps its course)")
    gamma: Num = Field(1.0, gt=0, le=1.0, description="barrier rate: a gap may shrink to (1 - gamma) of its "
                       "margin per step (1: only contact at the next sample is prevented)")
    obstacles: Annotated[list[Obstacle], _FailFast()] = Field(
        default_factory=list, max_length=MAX_OBSTACLES, description="static discs in the way")
    solve: Literal["joint", "each"] = Field("joint", description="joint: one speed QP per cluster of followers "
                                            "that must give way together; each: one per robot, the shortfall split")


STALE_AFTER = 50     # network.stale_after's default, periods (docs/NETWORK.md, "Bounded belief")


class Network(_Model):
    """Imperfect communication (docs/NETWORK.md): per directed link j -> i (leader -> pinned followers
    included) and sampling period, one message; lost, late or out of range. Without this section, or with
    loss 0, delay 0 and no range, every message arrives at once as before (the same results, bit for bit)."""
    loss: Num = Field(0.0, ge=0.0, lt=1.0, description="long-run fraction of messages lost on each directed "
                      "link (0 <= loss < 1)")
    burst: Num = Field(1.0, ge=1.0, le=1000.0, description="mean length of a run of lost messages, periods: 1 "
                       "means independent (Bernoulli) losses, larger a two-state Gilbert-Elliott channel with the "
                       "same mean loss")
    delay: Int = Field(0, ge=0, le=50, description="whole sampling periods a message takes to arrive")
    range: Optional[Num] = Field(None, gt=0.0, le=BIG, description="a link carries messages only while its two "
                                 "robots are within this distance, m; empty: unlimited")
    seed: Int = Field(0, ge=0, le=2**63 - 1, description="seed of the loss draws: the same seed gives the same run")
    stale_after: Int = Field(STALE_AFTER, ge=0, le=100000, description="periods a receiver dead-reckons a silent "
                             "follower; older, it is unknown and its term leaves the receiver's sums, as a failed "
                             "sender's does (the leader's commanded twist is dead-reckoned without bound)")

    @model_validator(mode="after")
    def _chain(self):
        if self.burst > 1.0 and self.loss > 0.0 and self.loss / (1.0 - self.loss) > self.burst:
            raise ValueError(
                f"burst: a mean run of {self.burst:g} lost messages cannot give a loss of {self.loss:g} (the "
                f"good runs would be shorter than one period); use burst >= loss / (1 - loss) = "
                f"{self.loss / (1.0 - self.loss):.3g}, or burst = 1 (independent losses)")
        return self

    @property
    def neutral(self) -> bool:
        """Whether every message arrives at once (loss 0, delay 0, no range): then the section changes nothing."""
        return self.loss == 0.0 and self.delay == 0 and self.range is None


class Preset(_Model):
    """A whole design, as saved and loaded (JSON, schema_version 1)."""
    schema_version: Int
    name: str = Field(max_length=200)
    description: str = Field("", max_length=10000)
    duration: Num = Field(gt=0, le=1e6, description="simulated time, s")
    leader: Leader
    followers: list[Follower] = Field(min_length=1, max_length=MAX_FOLLOWERS)
    graph: Graph
    mpc: Mpc = Field(default_factory=Mpc)
    limits: Limits = Field(default_factory=Limits)
    coordination: Coordination = Field(default_factory=Coordination)
    solver: Solver = Field(default_factory=Solver)
    safety: Optional[Safety] = Field(None, description="robot bodies and obstacles; empty: points, no obstacles")
    events: Optional[Annotated[list[Event], _FailFast()]] = Field(
        None, max_length=MAX_TIMELINE, description="changes over time: formation, edge, pin, fail "
        "(docs/SCENARIO.md); same-time events apply in the order given; empty: nothing changes")
    network: Optional[Network] = Field(None, description="imperfect communication: loss, burst, delay, range, "
                                       "seed; empty: every message arrives at once")

    @field_validator("schema_version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != SCHEMA_VERSION:
            raise ValueError(f"unsupported schema_version {v}; this program reads version {SCHEMA_VERSION}")
        return v

    @model_validator(mode="after")
    def _consistent(self):
        errs: list[str] = []
        M = len(self.followers)
        g = self.graph
        if len(g.B) != M:
            errs.append(f"graph.B: has {len(g.B)} entries, expected {M} (one per follower)")
        for i, b in enumerate(g.B):
            if b < 0 and len(errs) <= MAX_ERRORS:
                errs.append(f"graph.B.{i}: pinning weight {b} is negative; use 0 (not pinned) or > 0")
        if g.A is not None:
            if len(g.A) != M:
                errs.append(f"graph.A: has {len(g.A)} rows, expected {M} (one per follower)")
            for i, row in enumerate(g.A):
                if len(errs) > MAX_ERRORS:
                    break
                if len(row) != M:
                    errs.append(f"graph.A.{i}: has {len(row)} entries, expected {M}")
                    continue
                for j, a in enumerate(row):
                    if a < 0:
                        errs.append(f"graph.A.{i}.{j}: weight {a} is negative; use 0 (no edge) or > 0")
                    if i == j and a != 0:
                        errs.append(f"graph.A.{i}.{j}: the diagonal must be 0 (a robot does not listen to itself)")
        else:
            for n, e in enumerate(g.edges or []):
                if len(errs) > MAX_ERRORS:
                    break
                where = f"graph.edges.{n}"
                if len(e) not in (2, 3):
                    errs.append(f"{where}: expected [j, i] or [j, i, w], got {len(e)} numbers")
                    continue
                src, dst = e[0], e[1]
                if src != int(src) or dst != int(dst):
                    errs.append(f"{where}: follower numbers must be integers")
                    continue
                if not (1 <= src <= M and 1 <= dst <= M):
                    errs.append(f"{where}: followers are numbered 1..{M}, got [{src:g}, {dst:g}]")
                elif dst == src:
                    errs.append(f"{where}: an edge from a follower to itself is not allowed")
                if len(e) == 3 and not e[2] > 0:
                    errs.append(f"{where}: weight {e[2]} must be > 0")
                elif len(e) == 3 and e[2] > BIG:
                    errs.append(f"{where}: weight {e[2]:g} is larger than the limit of {BIG:g}")
        ts = [e.t for e in self.leader.schedule or []]
        errs += [f"leader.schedule.{n}.t: {ts[n]:g} s is not after the previous entry's {ts[n - 1]:g} s "
                 "(the schedule's times must increase)" for n in range(1, len(ts)) if not ts[n] > ts[n - 1]][:5]
        errs += _event_errors(self.events or [], M)
        if not errs and self.coordination.order == "topological":
            errs += order_errors(self.adjacency())
        steps = self.duration / self.mpc.T
        if steps > MAX_STEPS:
            errs.append(f"duration: {self.duration:g} s at T = {self.mpc.T:g} s is {steps:.4g} steps; "
                        f"the limit is {MAX_STEPS} steps (duration / T)")
        elif round(steps) < 1:
            errs.append(f"duration: {self.duration:g} s is shorter than one sampling period (T = {self.mpc.T:g} s); "
                        "the run would have no steps")
        if len(errs) > MAX_ERRORS:
            errs = errs[:MAX_ERRORS] + [f"graph: ... and more problems like these (only the first {MAX_ERRORS} "
                                        "are listed)"]
        if errs:
            raise ValueError("\n".join(errs))
        return self

    def adjacency(self):
        """The adjacency matrix A (M, M) as nested lists, whichever form the preset uses."""
        M = len(self.followers)
        if self.graph.A is not None:
            return [list(map(float, r)) for r in self.graph.A]
        A = [[0.0] * M for _ in range(M)]
        for e in self.graph.edges or []:
            A[int(e[1]) - 1][int(e[0]) - 1] = float(e[2]) if len(e) == 3 else 1.0
        return A

    def to_json(self) -> str:
        """Canonical JSON text; unset optional fields are left out so a reload gives the same preset."""
        return json.dumps(self.model_dump(mode="json", exclude_none=True), indent=2) + "\n"


def _event_errors(events: list[Event], M: int) -> list[str]:
    """What the events say about followers that do not exist (numbered 1..M) or patterns of the wrong size."""
    errs: list[str] = []
    for n, ev in enumerate(events):
        if len(errs) > MAX_ERRORS:
            break
        where = f"events.{n}"
        if ev.formation is not None and len(ev.formation) != M:
            errs.append(f"{where}.formation: has {len(ev.formation)} slots, expected {M} (one per follower)")
        if ev.edge is not None:
            j, i = ev.edge
            if not (1 <= j <= M and 1 <= i <= M):
                errs.append(f"{where}.edge: followers are numbered 1..{M}, got [{j}, {i}]")
            elif i == j:
                errs.append(f"{where}.edge: an edge from a follower to itself is not allowed")
        for key in ("pin", "fail"):
            i = getattr(ev, key)
            if i is not None and not 1 <= i <= M:
                errs.append(f"{where}.{key}: followers are numbered 1..{M}, got {i}")
    return errs


def finite(x: float) -> bool:
    """Whether x is a finite number."""
    return math.isfinite(x)
