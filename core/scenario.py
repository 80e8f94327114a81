"""A validated preset turned into arrays: what the engine runs."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .graph import pinned_laplacian
from .model import unicycle_step
from .preset import Network, Preset
from .preset_io import read_preset
from .safety import SafetySpec
from .timeline import Timeline


@dataclass(frozen=True)
class Scenario:
    """Arrays are robot-first: poses (M, 3) [m, m, rad], offsets (M, 2) m, A (M, M), B (M,)."""
    preset: Preset
    leader_pose: np.ndarray
    v_L: float
    omega_L: float
    poses: np.ndarray
    offsets: np.ndarray
    A: np.ndarray
    B: np.ndarray
    T: float
    N: int
    Nu: int
    Q: float
    R: float
    alpha: float
    v_min: float
    v_max: float
    omega_max: float
    dv_max: float
    domega_max: float
    e_max: float
    scheme: str
    max_rounds: int
    coord_tol: float
    method: str
    solver_tol: float
    max_iter: int
    warm_start: bool
    duration: float
    F: np.ndarray = field(repr=False)
    origin: np.ndarray = field(default_factory=lambda: np.zeros(2))   # of the transform's coordinates, m
    step_budget: int | None = None    # GPNN iterations of one robot's QP per step (all rounds); None: max_iter
    safety: SafetySpec | None = None  # bodies and obstacles (None: points, nothing avoided)
    # a scenario that changes over time (core.timeline, docs/SCENARIO.md); None: nothing changes
    timeline: Timeline | None = field(default=None, repr=False)
    sign: float | None = None         # the transform's sign s in force (None: common_sign(omega_L))
    failed: np.ndarray | None = None  # (M,) bool: followers that have failed (None: none)
    phase_of: Scenario | None = field(default=None, repr=False, compare=False)   # the base of a phase
    network: Network | None = None    # imperfect communication; None: perfect (no section, or a neutral one)
    order: str | None = None          # coordination.order (core.topo); None: 'jacobi'

    @property
    def iter_budget(self) -> int:
        """GPNN iterations one robot's QP may take in one step over all rounds (solver.step_budget or max_iter)."""
        return self.max_iter if self.step_budget is None else self.step_budget

    @property
    def M(self) -> int:
        """Number of followers."""
        return len(self.B)

    def leader_path(self) -> np.ndarray:
        """The leader's poses at every sample of the run (steps + 1, 3) [m, m, rad]: exact arcs of its
        twist, closed form (per schedule entry when the leader has one, core.timeline)."""
        if self.timeline is not None:
            return self.timeline.leader_path(self.leader_pose)
        return unicycle_step(np.asarray(self.leader_pose, float), self.v_L, self.omega_L,
                             self.T * np.arange(self.steps + 1.0))

    @property
    def steps(self) -> int:
        """Number of control periods T in the run's duration (both in s)."""
        return int(round(self.duration / self.T))

    @classmethod
    def from_preset(cls, p: Preset) -> Scenario:
        """The arrays of a validated Preset (no further checks)."""
        A = np.array(p.adjacency(), dtype=float).reshape(len(p.followers), len(p.followers))
        B = np.array(p.graph.B, dtype=float)
        lim, mpc, co, so = p.limits, p.mpc, p.coordination, p.solver
        return cls(
            preset=p,
            leader_pose=np.array(p.leader.pose, dtype=float),
            v_L=float(p.leader.v), omega_L=float(p.leader.omega),
            poses=np.array([f.pose for f in p.followers], dtype=float).reshape(-1, 3),
            offsets=np.array([f.offset for f in p.followers], dtype=float).reshape(-1, 2),
            A=A, B=B, T=mpc.T, N=mpc.N, Nu=mpc.Nu, Q=mpc.Q, R=mpc.R, alpha=mpc.alpha,
            v_min=lim.v_lower, v_max=lim.v_max, omega_max=lim.omega_max, dv_max=lim.dv_max,
            domega_max=lim.domega_max, e_max=lim.e_max,
            scheme=co.scheme, max_rounds=co.max_rounds, coord_tol=co.tol, order=co.order,
            method=so.method, solver_tol=so.tol, max_iter=so.max_iter, warm_start=so.warm_start,
            step_budget=so.step_budget, safety=SafetySpec.from_preset(p.safety),
            network=p.network if p.network is not None and not p.network.neutral else None,
            duration=p.duration, F=pinned_laplacian(A, B),
            origin=np.array(p.leader.pose[:2], dtype=float) if mpc.frame == "leader_start" else np.zeros(2),
            timeline=Timeline.from_preset(p),
        )

    def with_preset_changes(self, **changes) -> Scenario:
        """A new scenario from a nested update of the preset, e.g. mpc={'R': 1000}; validated."""
        from .preset_io import parse_preset
        data = self.preset.model_dump(mode="json", exclude_none=True)
        for k, v in changes.items():
            if isinstance(v, dict) and isinstance(data.get(k), dict):
                data[k] = {**data[k], **v}
            else:
                data[k] = v
        return Scenario.from_preset(parse_preset(data))


def load_preset(path) -> Scenario:
    """Read, validate and convert a preset file (raises PresetError naming each bad field)."""
    return Scenario.from_preset(read_preset(path))


def scenario_from_dict(data) -> Scenario:
    """Validate and convert a preset given as a dict or JSON text (parse_preset); raises PresetError."""
    from .preset_io import parse_preset
    return Scenario.from_preset(parse_preset(data))


__all__ = ["Scenario", "load_preset", "scenario_from_dict", "replace"]
