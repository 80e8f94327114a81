"""A scenario that changes over time: the leader's schedule and the events of a preset (docs/SCENARIO.md).

Everything happens on the sampling grid t_k = k T. A change at step k holds from t_k on: the leader's
twist over [t_k, t_k+1) is the one in force at k, and the sample recorded at t_k already shows the
errors of the new phase (the controller acts on them in step k). Changes at or after the end do nothing.
A Scenario with a timeline is the *base* (the preset as written); ``at_step(sc, k)`` is the phase
scenario in force at step k: the base with every change up to k applied (all changes set a value, so
the result depends only on k, never on the path there).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from .graph import pinned_laplacian
from .measures import largest_error, settling_time, shape_error
from .model import common_sign, unicycle_step

if TYPE_CHECKING:
    from .preset import Preset
    from .scenario import Scenario

GRID_TOL = 1e-9      # |t / T - k| below this is on the grid; above it the time is rounded (and the check says so)
SETTLE_TOL = 1e-2    # the consensus error under which a phase counts as settled (metrics.CONVERGED_TOL)


@dataclass(frozen=True)
class Change:
    """One event on the grid: step k, kind ('formation', 'edge', 'pin', 'fail'), 0-based data, its text."""
    k: int
    kind: str
    data: tuple
    text: str


@dataclass(frozen=True)
class Timeline:
    """The leader's twist by step (entry n holds from step ks[n] on; ks[0] = 0) and the events by step.

    ks (n,) int, v (n,) m/s, omega (n,) rad/s; changes sorted by step, same-step ones in the preset's
    order; steps: the run's length; notes: what the check says (rounded times, changes after the end)."""
    ks: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    changes: tuple[Change, ...]
    steps: int
    T: float
    notes: tuple[str, ...]

    @classmethod
    def from_preset(cls, p: Preset) -> Timeline | None:
        """The timeline of a validated preset; None without schedule and events (nothing changes)."""
        sched, events = p.leader.schedule or [], p.events or []
        if not sched and not events:
            return None
        T = p.mpc.T
        steps = int(round(p.duration / T))
        notes: list[str] = []

        def grid(t: float, where: str) -> int:
            k = int(round(t / T))
            if abs(t / T - k) > GRID_TOL:
                notes.append(f"{where}: t = {t:g} s is not on the sampling grid (T = {T:g} s); it is rounded "
                             f"to {k * T:g} s")
            if k >= steps:
                notes.append(f"{where}: t = {t:g} s is at or after the end of the run ({steps * T:g} s); it "
                             "does nothing")
            return k

        ks, vs, ws = [0], [float(p.leader.v)], [float(p.leader.omega)]
        for n, e in enumerate(sched):
            k = grid(e.t, f"leader.schedule.{n}")
            if k == ks[-1]:
                if n > 0 or k > 0:
                    notes.append(f"leader.schedule.{n}: falls on the same step as the entry before; it replaces it")
                del ks[-1], vs[-1], ws[-1]
            ks += [k]
            vs += [float(e.v)]
            ws += [float(e.omega)]
        changes = []
        for n, ev in enumerate(events):
            k = grid(ev.t, f"events.{n}")
            kind = ev.kind
            w = float(ev.weight or 0.0)
            if ev.formation is not None:
                data: tuple = (np.array(ev.formation, float).reshape(-1, 2),)
                text = "new formation"
            elif ev.edge is not None:
                j, i = ev.edge
                data, text = (i - 1, j - 1, w), f"a_{i}{j} (R{i} hears R{j}) = {w:g}"
            elif ev.pin is not None:
                data, text = (ev.pin - 1, w), f"b_{ev.pin} (leader pins R{ev.pin}) = {w:g}"
            else:
                i = int(ev.fail or 0)
                data, text = (i - 1,), f"R{i} fails"
            changes.append(Change(k, kind, data, text))
        changes.sort(key=lambda c: c.k)            # stable: same-step events keep the preset's order
        return cls(np.array(ks), np.array(vs), np.array(ws), tuple(changes), steps, T, tuple(notes))

    # -------------------------------------------------------------- what holds at a step
    def entry(self, k: int) -> int:
        """Index of the schedule entry in force at step k."""
        return int(np.searchsorted(self.ks, k, side="right")) - 1

    def sign_at(self, k: int) -> float:
        """The transform's sign s at step k: sign(omega_L) of the twist in force; through omega_L = 0 the
        sign in force before is kept (the model is exact for either sign there, so nothing jumps); +1 if
        the leader has not turned yet."""
        w = self.omega[: self.entry(k) + 1]
        nz = np.flatnonzero(w != 0)
        return common_sign(float(w[nz[-1]])) if len(nz) else 1.0

    @property
    def change_steps(self) -> frozenset[int]:
        """Steps 1..steps-1 at which anything changes (step 0 is the start)."""
        ks = {int(k) for k in self.ks[1:]} | {c.k for c in self.changes}
        return frozenset(k for k in ks if 0 < k < self.steps)

    def phase_starts(self) -> list[int]:
        """Steps at which phases start: 0 and every change step."""
        return [0, *sorted(self.change_steps)]

    def twists(self, K: int) -> tuple[np.ndarray, np.ndarray]:
        """The leader's (v (K,) m/s, omega (K,) rad/s) over the periods [t_k, t_k+1), k < K."""
        idx = np.searchsorted(self.ks, np.arange(K), side="right") - 1
        return self.v[idx], self.omega[idx]

    def leader_path(self, pose0: np.ndarray, K: int | None = None) -> np.ndarray:
        """The leader's poses at samples 0..K (K+1, 3) (default: the whole run): exact arcs, closed form
        per schedule entry from the pose where the entry starts."""
        K = self.steps if K is None else K
        out = np.empty((K + 1, 3))
        pose = np.asarray(pose0, float)
        bounds = [*[int(k) for k in self.ks], K]
        for n in range(len(self.ks)):
            a, b = min(bounds[n], K), min(max(bounds[n + 1], bounds[n]), K)
            if n + 1 < len(self.ks) and b <= a:
                continue
            t = self.T * np.arange(b - a + 1.0)
            out[a:b + 1] = unicycle_step(pose, self.v[n], self.omega[n], t)
            pose = out[b]
        return out

    def at_step(self, base: Scenario, k: int) -> Scenario:
        """The phase scenario at step k: twist, sign, pattern, graph and failures of every change <= k."""
        n = self.entry(k)
        offsets, A, B = base.offsets, base.A.copy(), base.B.copy()
        failed = np.zeros(base.M, bool)
        for c in self.changes:
            if c.k > k:
                break
            if c.kind == "formation":
                offsets = c.data[0]
            elif c.kind == "edge":
                A[c.data[0], c.data[1]] = c.data[2]
            elif c.kind == "pin":
                B[c.data[0]] = c.data[1]
            else:
                failed[c.data[0]] = True
        if failed.any():           # a failed follower sends nothing and listens to nobody: its row of F is 0
            A[:, failed] = 0.0
            A[failed, :] = 0.0
            B[failed] = 0.0
        return replace(base, v_L=float(self.v[n]), omega_L=float(self.omega[n]), offsets=offsets, A=A, B=B,
                       F=pinned_laplacian(A, B), sign=self.sign_at(k), failed=failed if failed.any() else None,
                       phase_of=base)


def base_of(sc: Scenario) -> Scenario:
    """The scenario a phase scenario was derived from (itself when it is not one)."""
    return sc.phase_of if sc.phase_of is not None else sc


def at_step(sc: Scenario, k: int) -> Scenario:
    """The scenario in force at step k: sc itself without a timeline (bit for bit), else its phase."""
    tl = sc.timeline
    return sc if tl is None else tl.at_step(base_of(sc), k)


def leader_twist(sc: Scenario, K: int, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The leader's (v (K,), omega (K,)) over K periods from time t0 (s; a windowed record's first
    sample), schedule included."""
    tl = sc.timeline
    if tl is None:
        return np.full(K, sc.v_L), np.full(K, sc.omega_L)
    first = int(round(t0 / tl.T))
    v, w = tl.twists(first + K)
    return v[first:], w[first:]


def event_times(sc: Scenario) -> list[float]:
    """Times (s) at which the scenario changes during the run (phase starts after 0), for plots."""
    tl = sc.timeline
    return [] if tl is None else [k * tl.T for k in tl.phase_starts()[1:]]


def live_scenario(sc: Scenario) -> tuple[Scenario, np.ndarray]:
    """(the phase without its failed followers, indices (n,) of the followers kept), for the analysis."""
    if sc.failed is None:
        return sc, np.arange(sc.M)
    keep = np.flatnonzero(~sc.failed)
    A, B = sc.A[np.ix_(keep, keep)], sc.B[keep]
    return replace(sc, A=A, B=B, F=pinned_laplacian(A, B), poses=sc.poses[keep], offsets=sc.offsets[keep],
                   failed=None), keep


def phase_analysis(sc: Scenario) -> list[dict]:
    """Each phase's predictions (no run needed): start (s), what changed, the leader's twist and sign,
    spanning tree, unreachable and failed followers (1-based), the heading loop's spectral radius and
    the lateral decay rate (core.analysis on the phase's live followers)."""
    from .analysis import analyze
    tl = sc.timeline
    if tl is None:
        return []
    base = base_of(sc)
    out = []
    for k in tl.phase_starts():
        ph = tl.at_step(base, k)
        live, keep = live_scenario(ph)
        an = analyze(live) if len(keep) else None
        what = [c.text for c in tl.changes if c.k == k]
        if k in {int(x) for x in tl.ks[1:]}:
            what.insert(0, f"leader v = {ph.v_L:g} m/s, omega = {ph.omega_L:g} rad/s")
        out.append({
            "start": round(k * tl.T, 12), "start_step": k, "changes": what,
            "leader": {"v": ph.v_L, "omega": ph.omega_L}, "sign": ph.sign,
            "spanning_tree": True if an is None else an.spanning_tree,
            "unreachable_followers": [] if an is None else [int(keep[u - 1]) + 1 for u in an.unreachable],
            "failed_followers": [] if ph.failed is None else [int(i) + 1 for i in np.flatnonzero(ph.failed)],
            "heading_loop_spectral_radius": None if an is None else an.heading_loop_spectral_radius,
            "lateral_decay_rate": float(ph.alpha * abs(ph.omega_L)),
        })
    return out


def phase_summary(result) -> tuple[list[dict], float]:
    """(phases, time without a spanning tree in s) of a run: phase_analysis plus, from the record, each
    phase's end (s), the largest and the final consensus error of its live followers, and its settling
    time after the phase start (s; the errors stay below SETTLE_TOL from then to the phase's end; None:
    not within the phase), and the live followers' shape error at its last sample (m); these are None for
    a phase before the start of a windowed record (Simulation(history=H)). Phases after an early stop
    are left out."""
    sc = result.scenario
    t = result.t
    tl = sc.timeline
    first = int(round(t[0] / tl.T)) if len(t) else 0      # a windowed record (history=H) starts later
    K = len(t) - 1
    phases = [p for p in phase_analysis(sc) if p["start_step"] <= first + K]
    base = base_of(sc)
    for n, p in enumerate(phases):
        p["end"] = phases[n + 1]["start"] if n + 1 < len(phases) else round(float(t[-1]), 12)
        k0 = max(p["start_step"] - first, 0)           # record indices of the phase's samples k0..k1-1
        k1 = phases[n + 1]["start_step"] - first if n + 1 < len(phases) else K + 1
        ph = tl.at_step(base, p["start_step"])
        live = live_scenario(ph)[1]
        err = largest_error(result.e1[k0:k1][:, live], result.e2[k0:k1][:, live])
        if k1 <= k0 or not len(live):                  # before a windowed record, or nobody left
            p.update(peak_error=None, final_error=None, settling_time=None, shape_error=None)
            continue
        cut = getattr(result, "cut_off", None)         # cut-off followers' errors say nothing: never settled
        if cut is not None and len(cut) and cut[:, live].any():
            at = np.concatenate([cut, cut[-1:]])[k0:k1][:, live].any(axis=1)
            ts = settling_time(t[k0:k1], np.where(at, np.inf, err), SETTLE_TOL)
        else:
            ts = settling_time(t[k0:k1], err, SETTLE_TOL)
        p["peak_error"] = float(err.max())
        p["final_error"] = float(err[-1])
        p["settling_time"] = None if ts is None else round(float(ts - p["start"]), 12)
        # the live followers' shape error at the phase's last sample, m (orphans' errors read 0: this does not)
        p["shape_error"] = float(shape_error(result.poses[k1 - 1][live], ph.offsets[live]))
    lost = sum(p["end"] - p["start"] for p in phases if not p["spanning_tree"])
    return phases, float(lost)


def phase_lines(phases: list[dict]) -> list[str]:
    """The phases in words, one line each (CLI)."""
    out = []
    for p in phases:
        what = "; ".join(p["changes"]) or "start"
        tree = "spanning tree" if p["spanning_tree"] else \
            "NO spanning tree (unreachable: " + ", ".join(f"R{i}" for i in p["unreachable_followers"]) + ")"
        rho = p["heading_loop_spectral_radius"]
        line = (f"  {p['start']:g} s" + (f"-{p['end']:g} s" if "end" in p else "") + f": {what}. {tree}, "
                f"heading radius {'n/a' if rho is None else f'{rho:.3f}'}, lateral decay "
                f"{p['lateral_decay_rate']:.3g} 1/s (s = {p['sign']:+g})")
        if p["failed_followers"]:
            line += "; failed: " + ", ".join(f"R{i}" for i in p["failed_followers"])
        if p.get("peak_error") is not None:
            st = p["settling_time"]
            line += (f"; peak error {p['peak_error']:.3g}, settled below {SETTLE_TOL:g} "
                     + (f"{st:.3g} s after the start" if st is not None else "not within the phase")
                     + f" (end {p['final_error']:.3g}); shape error at the end {p['shape_error']:.3g} m")
        out.append(line)
    return out
