"""Generate the bundled presets derived from the paper's case (deterministic; run from anywhere):

    python presets/make_scaling.py

- scaling presets for the benchmark: swarm-{tree,chain}-{5,20,100,1000}.json;
- large-16.json (16 followers on a 4x4 grid, binary tree);
- teaching variants of paper-section-vi.json: paper-hold.json, paper-hold-r1000.json,
  no-spanning-tree.json, leader-straight.json;
- robots with bodies (docs/SAFETY.md): paper-bodies.json and paper-bodies-no-avoid.json (an obstacle on
  R1's slot when the leader passes the top of its circle), swap-four.json (four followers each start in
  another one's slot), squeeze-two-obstacles.json (the forming pentagon passes between two discs),
  crowd-grid-36.json (a 6x6 grid that must pass through itself, real robot limits; issue 21).

Grid presets: slots on a square grid 0.3 m apart centred on the leader, robots started near their
slots with small deterministic offsets (at most 5 cm, 0.1 rad), the paper's weights, 'exchange'.
Graphs are edge lists [j, i] (follower i receives from j): binary tree (the leader pins R1, Rk listens
to R(k // 2)) or directed chain (the leader pins R1, Rk listens to R(k-1)).
"""
from __future__ import annotations

import copy
import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
PAPER = HERE / "paper-section-vi.json"
SPACING = 0.3
SIZES = (5, 20, 100, 1000)


def _r(x: float) -> float:
    return round(x, 6)


def grid_offsets(M: int, spacing: float = SPACING) -> list[list[float]]:
    """M slots, row by row, on a ceil(sqrt(M))-column grid centred on the leader."""
    cols = math.ceil(math.sqrt(M))
    rows = math.ceil(M / cols)
    out = []
    for k in range(M):
        r, c = divmod(k, cols)
        out.append([_r((c - (cols - 1) / 2) * spacing), _r(((rows - 1) / 2 - r) * spacing)])
    return out


def start_poses(leader_pose, offsets) -> list[list[float]]:
    """Near each slot: deterministic offsets up to 5 cm in x, y and 0.1 rad in heading."""
    x0, y0, th0 = leader_pose
    poses = []
    for k, (px, py) in enumerate(offsets, start=1):
        poses.append([_r(x0 + px + 0.05 * math.sin(1.7 * k)),
                      _r(y0 + py + 0.05 * math.cos(2.3 * k)),
                      _r(th0 + 0.1 * math.sin(0.9 * k))])
    return poses


def tree_edges(M: int) -> list[list[int]]:
    return [[k // 2, k] for k in range(2, M + 1)]


def chain_edges(M: int) -> list[list[int]]:
    return [[k - 1, k] for k in range(2, M + 1)]


def paper() -> dict:
    return json.loads(PAPER.read_text(encoding="utf-8"))


def grid_preset(M: int, graph: str, name: str, description: str, duration: float = 30.0) -> dict:
    base = paper()
    offsets = grid_offsets(M)
    poses = start_poses(base["leader"]["pose"], offsets)
    edges = tree_edges(M) if graph == "tree" else chain_edges(M)
    return {
        "schema_version": 1,
        "name": name,
        "description": description,
        "duration": duration,
        "leader": copy.deepcopy(base["leader"]),
        "followers": [{"pose": p, "offset": o} for p, o in zip(poses, offsets)],
        "graph": {"edges": edges, "B": [1] + [0] * (M - 1)},
        "mpc": copy.deepcopy(base["mpc"]),
        "limits": copy.deepcopy(base["limits"]),
        "coordination": copy.deepcopy(base["coordination"]),
        "solver": copy.deepcopy(base["solver"]),
    }


def scaling_presets() -> dict[str, dict]:
    out = {}
    for M in SIZES:
        out[f"swarm-tree-{M}.json"] = grid_preset(
            M, "tree", f"Swarm of {M}, binary tree",
            f"Scaling case for the benchmark: {M} followers on a square grid of slots 0.3 m apart centred on "
            "the leader, started a few centimetres from their slots. Binary-tree graph: the leader tells R1, "
            "and every other robot Rk listens to R(k/2 rounded down), so information needs only about "
            f"log2({M}) hops. Paper weights (Q = 1e4, R = 10), plans exchanged between neighbours.")
        out[f"swarm-chain-{M}.json"] = grid_preset(
            M, "chain", f"Swarm of {M}, directed chain",
            f"Scaling case for the benchmark: {M} followers on a square grid of slots 0.3 m apart centred on "
            "the leader, started a few centimetres from their slots. Chain graph: the leader tells R1, R2 "
            f"listens to R1, R3 to R2 and so on, so the leader's information needs {M} hops to reach the "
            "last robot. Paper weights (Q = 1e4, R = 10), plans exchanged between neighbours.")
    return out


def large_16() -> dict:
    return grid_preset(
        16, "tree", "16 robots on a 4x4 grid (binary tree)",
        "Sixteen followers keep a 4x4 grid of slots 0.3 m apart around the leader, which drives a circle "
        "(v_L = 0.4 m/s, omega_L = 0.2 rad/s). They start a few centimetres from their slots. Graph: the "
        "leader tells R1; every other robot Rk listens to R(k/2 rounded down), a binary tree of depth 4. "
        "Paper weights, plans exchanged between neighbours: the formation converges.",
        duration=30.0)


def variant(name: str, description: str, changes: dict) -> dict:
    """The paper's case with a new name and description and some sections' keys replaced."""
    p = paper()
    p["name"], p["description"] = name, description
    for section, values in changes.items():
        p.setdefault(section, {}).update(values)
    return p


def paper_variants() -> dict[str, dict]:
    A = paper()["graph"]["A"]
    A[1] = [0, 0, 0, 0, 1]     # R2 receives only from R5
    A[4] = [0, 1, 0, 0, 0]     # R5 receives only from R2
    return {
        "paper-hold.json": variant(
            "Paper case with 'hold'",
            "The paper's Section VI case, but each robot guesses its neighbours' future turning by holding "
            "their last inputs ('hold', the paper's Remark 2) instead of exchanging plans. With Q = 1e4, R = 10 "
            "the guess is wrong enough to amplify errors: the heading loop's spectral radius is 1.65 > 1 and "
            "the formation diverges (speeds of tens of m/s). A teaching case: compare with paper-hold-r1000.",
            {"coordination": {"scheme": "hold"}}),
        "paper-hold-r1000.json": variant(
            "Paper case with 'hold' and R = 1000",
            "The paper's Section VI case with 'hold' (neighbours' last inputs held) and a larger increment "
            "weight R = 1000. Smoother input changes make the wrong guesses harmless: the heading loop is "
            "stable (spectral radius 0.94) and the formation converges (shape error about 2.3e-3 m at 30 s), "
            "more slowly than with plan exchange.",
            {"coordination": {"scheme": "hold"}, "mpc": {"R": 1000.0}}),
        "no-spanning-tree.json": variant(
            "No spanning tree (R2 and R5 cut off)",
            "The paper's case with a broken graph: the leader pins R1, and R1, R3, R4 still pass its "
            "information around, but R2 and R5 listen only to each other. No path leads from the leader to R2 "
            "or R5, so F is singular: those two can agree with each other while sitting away from their slots. "
            "The run works, the design does not.",
            {"graph": {"A": A}}),
        "leader-straight.json": variant(
            "Leader drives straight (omega_L = 0)",
            "The paper's case with a leader that does not turn (omega_L = 0). This breaks the paper's "
            "Assumption 1: the sideways (z3) errors are not controllable and never change, so the followers "
            "line up in heading and along the path but cannot reach their slots sideways.",
            {"leader": {"omega": 0.0}}),
    }


BODY = 0.05           # m, the body radius of the safety presets
R1_OBSTACLE = {"center": [3.5, 6.45], "radius": 0.08}    # R1's slot when the leader tops its circle (t = 15.7 s)


def swap_four() -> dict:
    """Four followers in a square of slots 0.4 m from the leader; R1 starts in R2's slot and R2 in R1's,
    R3 and R4 likewise; each pinned to the leader."""
    p = paper()
    L = p["leader"]["pose"]
    slots = [[0.0, 0.4], [0.4, 0.0], [0.0, -0.4], [-0.4, 0.0]]
    start = [1, 0, 3, 2]
    p["name"] = "Swap: four robots start in each other's slots"
    p["description"] = (
        "Four followers with bodies of radius 0.05 m, slots 0.4 m around the leader (a square); R1 and R2 "
        "start in each other's slots, R3 and R4 too, so each pair must cross. Every follower is pinned to the "
        "leader. Without avoidance two pairs touch while crossing; with it (the default here) nobody touches "
        "and the formation forms as fast. Turn 'avoid' off to see the contacts.")
    p["followers"] = [{"pose": [_r(L[0] + slots[j][0]), _r(L[1] + slots[j][1]), 0.0], "offset": slots[i]}
                      for i, j in enumerate(start)]
    p["graph"] = {"A": [[0] * 4 for _ in range(4)], "B": [1, 1, 1, 1]}
    p["duration"] = 40.0
    p["safety"] = {"radius": BODY, "avoid": True}
    return p


CROWD_LIMITS = {"v_max": 1.0, "v_min": -1.0, "omega_max": 2.0, "dv_max": 0.5, "domega_max": 1.0, "e_max": 10.0}


def crowd_grid(n: int = 6, spacing: float = 0.5, turn_deg: float = 45.0) -> dict:
    """n x n followers whose slots are a square grid (spacing m) around the leader; they start on the same
    grid turned by turn_deg about the leader, so the paths to the slots cross each other at angles. Not
    head-on: the filter is speed-only, and two robots driving straight at each other can only stop."""
    p = paper()
    L = p["leader"]["pose"]
    M = n * n
    slots = grid_offsets(M, spacing)
    a = math.radians(turn_deg)
    p["name"] = f"Crowd: a {n}x{n} grid turns through itself"
    p["description"] = (
        f"{M} followers with bodies of radius 0.1 m and the limits of a real robot (|v| <= 1 m/s, |omega| <= "
        f"2 rad/s, speed changes <= 0.5 m/s per period). Their slots are a {n}x{n} grid {spacing:g} m apart "
        f"around the leader; they start on the same grid turned by {turn_deg:g} degrees, so every robot must "
        "pass through the crowd, and the paths cross at angles, as in a real crowd (not head-on: the filter "
        "only changes speeds, and two robots driving straight at each other could only stop). Binary-tree "
        "graph. Avoidance is on (joint QP, gamma 0.3: gaps close at most 70% per period): no contact begins "
        "during the run and it settles as fast as without bodies. Turn 'avoid' off to see about 20 pairs touch.")
    p["followers"] = [{"pose": [_r(L[0] + math.cos(a) * x - math.sin(a) * y),
                                _r(L[1] + math.sin(a) * x + math.cos(a) * y), 0.0], "offset": [x, y]}
                      for x, y in slots]
    p["graph"] = {"edges": tree_edges(M), "B": [1] + [0] * (M - 1)}
    p["limits"] = dict(CROWD_LIMITS)
    p["duration"] = 40.0
    p["safety"] = {"radius": 0.1, "avoid": True, "gamma": 0.3}
    return p


def safety_presets() -> dict[str, dict]:
    bodies = ("Robots as discs of radius 0.05 m (the paper's case). The leader and R2 start 0.3 m apart and "
              "pass within 0.019 m of each other at t = 0.2 s, and an obstacle (radius 0.08 m) sits on R1's slot "
              "when the leader passes the top of its circle at t = 15.7 s. ")
    return {
        "paper-bodies.json": variant(
            "Paper case with bodies and an obstacle (avoiding)", bodies + "The followers avoid contacts: they "
            "slow down or stop when a contact is due at the next sample. No contact; the formation still forms.",
            {"safety": {"radius": BODY, "avoid": True, "obstacles": [R1_OBSTACLE]}}),
        "paper-bodies-no-avoid.json": variant(
            "Paper case with bodies and an obstacle (not avoiding)", bodies + "The followers do not avoid: R2 "
            "and the leader touch at the start and R1 drives through the obstacle. Compare with paper-bodies.",
            {"safety": {"radius": BODY, "avoid": False, "obstacles": [R1_OBSTACLE]}}),
        "swap-four.json": swap_four(),
        "crowd-grid-36.json": crowd_grid(),
        "squeeze-two-obstacles.json": {**variant(
            "Squeeze between two obstacles", "The paper's pentagon, bodies of radius 0.05 m, and two discs "
            "(radius 0.1 m) on either side of the formation's path at t = 5 s, 0.02 m outside the formed "
            "pentagon's bodies. The formation is still forming there: without avoidance one robot touches a "
            "disc and R2 touches the leader; with it (the default) nobody touches and the formation still "
            "settles when the paper's run does.",
            {"safety": {"radius": BODY, "avoid": True, "obstacles": [
                {"center": [4.836, 3.342], "radius": 0.1}, {"center": [5.522, 2.902], "radius": 0.1}]}}),
            "duration": 40.0},
    }


def all_presets() -> dict[str, dict]:
    return {**paper_variants(), "large-16.json": large_16(), **scaling_presets(), **safety_presets()}


def main(argv=None) -> int:
    sys.path.insert(0, str(HERE.parent))
    from core.preset import parse_preset, save_preset
    for name, data in all_presets().items():
        preset = parse_preset(data)            # validate before writing
        save_preset(preset, HERE / name)
        print(f"wrote presets/{name} ({len(preset.followers)} followers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
