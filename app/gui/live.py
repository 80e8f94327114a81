"""The live run a session plays: its Simulation and what the views read of it (no viser here).

Everything comes from the engine's own record (``Simulation.history``); the only series kept here is
the largest consensus error per sample, over the whole run (GUI_MAX_STEPS at most), for the settling
time and the divergence rule.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from core import Scenario, Simulation, metrics
from core.history import Ring
from core.limits import GUI_MAX_STEPS
from core.safety import contacts, robot_name

HISTORY_CAP = 3000       # periods the live Simulation keeps (bounded memory in endless runs)
TRAIL_CAP = 1500         # points per trail
CONTACT_CAP = 500        # contact marks kept (the first ones of a run stay)


@dataclass(frozen=True)
class Contact:
    """A contact that began at time t (s) at xy (m): two robots (0-based, M the leader) or a robot and an
    obstacle (obstacle: 0-based; then j is None); words: 'R2 and the leader touch'."""
    t: float
    xy: tuple[float, float]
    i: int
    j: int | None
    obstacle: int | None
    words: str


@dataclass(frozen=True)
class PlotData:
    """What the plots show, decimated to at most ``points`` samples. t (n,) s; e1 (n, M) rad;
    e2 (n, M, 2) m; shape (n,) m; tv with v (m/s), omega (rad/s), iterations and rounds ([heading,
    lateral]) for the inputs applied up to each time tv (nv,); largest (n,) the largest consensus error;
    ghost: the kept run's (t (g,), largest consensus error (g,), shape error (g,)), or None; predicted: the
    same of the current design's predicted run, or None."""
    t: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    shape: np.ndarray
    tv: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    iterations: np.ndarray
    rounds: np.ndarray
    largest: np.ndarray
    ghost: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    pair_distance: np.ndarray | None = None     # (n,) m, the smallest centre distance of two robots
    clearance: np.ndarray | None = None         # (n,) m, the smallest obstacle clearance (inf: no obstacles)
    predicted: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def decimate(n: int, cap: int) -> np.ndarray:
    """At most cap indices spread evenly over range(n), first and last included."""
    if n <= cap:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, cap).round().astype(int))


class LiveRun:
    """A Simulation advanced step by step, judged after each step by ``core.metrics.divergence``."""

    def __init__(self, scenario: Scenario):
        self.sim = Simulation(scenario, history=HISTORY_CAP)
        self._cons_t = Ring(GUI_MAX_STEPS + 1)
        self._cons = Ring(GUI_MAX_STEPS + 1)
        self._gaps = Ring(HISTORY_CAP + 1)     # [pair distance, obstacle clearance] per sample of the record
        self._touching: tuple[set[tuple[int, int]], set[tuple[int, int]]] = (set(), set())  # pairs, hits now
        self.contacts: list[Contact] = []
        self._settled_at: float | None = None   # the settling time so far, kept sample by sample
        self._after_bad = True                  # the last sample was at or above the tolerance (or none yet)
        self._note_error()
        self.start_error = self.consensus_now   # what growth is judged against
        self.watching = False                   # the user chose to watch a diverging run go on

    @property
    def scenario(self) -> Scenario:
        """The scenario the run uses now."""
        return self.sim.scenario

    @property
    def consensus_now(self) -> float:
        """The largest consensus error now over the followers alive (rad or m; core.metrics.consensus_error)."""
        e1, e2 = self.sim.errors
        failed = self.sim.scenario.failed
        if failed is not None:
            e1, e2 = e1[~failed], e2[~failed]
        return float(metrics.largest_error(e1, e2))

    @property
    def cut_off_now(self) -> bool:
        """Whether a follower alive now is cut off from the leader (core.cutoff): its errors say nothing."""
        cut = self.sim.cut_off_now
        failed = self.sim.scenario.failed
        return bool((cut if failed is None else cut & ~failed).any())

    def _note_error(self) -> None:
        e, t = self.consensus_now, self.sim.t
        self._cons_t.append(t)
        self._cons.append(e)
        # metrics.settling_time's rule, one sample at a time; a sample with a cut-off follower never settles
        if not e < metrics.CONVERGED_TOL or self.cut_off_now:
            self._settled_at, self._after_bad = None, True
        elif self._after_bad:
            self._settled_at, self._after_bad = t, False
        self._note_contacts()

    def _note_contacts(self) -> None:
        """The gaps now, and a Contact for every pair that touches now and did not at the last sample."""
        sim = self.sim
        spec = sim.scenario.safety
        c = contacts(np.array([sim.t]), sim.poses[None], sim.leader[None], spec)
        self._gaps.append([c.pair_distance[0], c.clearance[0]])
        M = sim.scenario.M
        P = np.vstack([sim.poses[:, :2], sim.leader[None, :2]])
        pairs, hits = self._touching
        for i, j in sorted(set(c.pairs) - pairs):
            xy = 0.5 * (P[i] + P[j])
            self._mark(Contact(sim.t, (float(xy[0]), float(xy[1])), i, j, None,
                               f"{robot_name(i, M)} and {robot_name(j, M)} touch"))
        for i, o in sorted(set(c.hits) - hits):
            self._mark(Contact(sim.t, (float(P[i, 0]), float(P[i, 1])), i, None, o,
                               f"{robot_name(i, M)} touches obstacle {o + 1}"))
        self._touching = (set(c.pairs), set(c.hits))

    def _mark(self, c: Contact) -> None:
        if len(self.contacts) < CONTACT_CAP:
            self.contacts.append(c)

    def contacts_until(self, t: float | None = None) -> list[Contact]:
        """The contacts that began up to time t (s; None: now)."""
        return [c for c in self.contacts if t is None or c.t <= t + 1e-9]

    def step(self) -> str | None:
        """Advance one period; the reason if the run has diverged (the run stays where it is), else None.
        While ``watching``, only an engine stop (a run that cannot go on) is a reason."""
        before = self.sim.scenario
        info = self.sim.step()
        if info is not None:
            self._note_error()
            if self.sim.scenario is not before:        # a timeline change (core.timeline) moved the goal
                self.start_error = max(self.start_error, self.consensus_now)
        if self.watching and not self.sim.stopped:
            return None
        return self.divergence()

    def divergence(self) -> str | None:
        """The engine's divergence rule on the run so far (growth judged against ``start_error``)."""
        sim = self.sim
        return metrics.divergence(self._cons_t.view(), self._cons.view(), sim.scenario.e_max,
                                  start=self.start_error, stopped=sim.stopped)

    def reconfigure(self, scenario: Scenario) -> None:
        """Take a live change (``core.simulate.reset_reason`` allows it); a change may move the goal, so
        growth is judged from the error it leaves."""
        self.sim.reconfigure(scenario)
        self.start_error = max(self.start_error, self.consensus_now)
        self.watching = False

    def settling_time(self, tol: float = metrics.CONVERGED_TOL) -> float | None:
        """Settling time of the run so far (s), None if not settled (or before the first step)."""
        if self.sim.k == 0:
            return None
        if tol == metrics.CONVERGED_TOL:
            return self._settled_at
        return metrics.settling_time(self._cons_t.view(), self._cons.view(), tol)

    def shape_now(self) -> float:
        """The shape error now, m."""
        return float(self.sim.history("shape")[-1])

    def trail_window(self, upto: int | None = None) -> tuple[int, np.ndarray]:
        """The last TRAIL_CAP positions up to record index upto (None: now): (the run's index of the first
        sample, positions (n, M + 1, 2) m, followers then the leader)."""
        h = self.sim.history
        n_rec = len(h("t"))
        end = n_rec if upto is None else upto + 1
        P = h("poses")[:end][-TRAIL_CAP:, :, :2]
        L = h("leader")[:end][-TRAIL_CAP:, :2]
        k0 = self.sim.k - n_rec + 1 + end - len(P)
        return k0, np.concatenate([P, L[:, None]], axis=1)

    def at(self, t: float) -> tuple[int, float]:
        """The record's sample nearest to time t (s) within the window kept: (index, its time s)."""
        ts = self.sim.history("t")
        k = int(np.clip(np.searchsorted(ts, t - 1e-9), 0, len(ts) - 1))
        return k, float(ts[k])

    def plot_data(self, points: int, ghost: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                  predicted: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> PlotData:
        """The record decimated for the plots (at most ``points`` samples per series, evenly spread: pass
        HISTORY_CAP + 1 for all of it and thin each plot with app.gui.thinning), with a ghost run's and the
        predicted run's (t, largest consensus error, shape error) if there are."""
        h = self.sim.history
        t = h("t")
        idx = decimate(len(t), points)
        v, w, it, ro = h("v"), h("omega"), h("iterations"), h("rounds")
        tv = t[len(t) - len(v):]
        if len(t) == self.sim.k + 1:          # from t = 0: no input yet at t = 0, drawn as zero
            M = self.scenario.M
            tv = t
            v, w = np.vstack([np.zeros((1, M)), v]), np.vstack([np.zeros((1, M)), w])
            it, ro = np.vstack([np.zeros((1, 2)), it]), np.vstack([np.zeros((1, 2)), ro])
        iv = decimate(len(tv), points)
        largest = self._cons.view()[-len(t):]
        gaps = self._gaps.view((2,))[-len(t):]
        return PlotData(t=t[idx], e1=h("e1")[idx], e2=h("e2")[idx], shape=h("shape")[idx], tv=tv[iv],
                        v=v[iv], omega=w[iv], iterations=np.asarray(it, float)[iv],
                        rounds=np.asarray(ro, float)[iv], largest=largest[idx], ghost=ghost,
                        pair_distance=gaps[idx, 0], clearance=gaps[idx, 1], predicted=predicted)

    def deviations(self) -> tuple[dict, list[int]]:
        """The departures from the QPs as posed over the record kept (core.metrics.deviations), and the last
        step's [input-bound rows widened, error-bound rows dropped, QPs not solved as posed, failed]."""
        h = self.sim.history
        keys = ("relaxed_rows", "relaxed", "dropped_rows", "unsolved", "failed")
        rec = SimpleNamespace(steps=len(h("v")), **{k: h(k) for k in keys})
        last = [int(np.sum(h(k)[-1])) if len(h(k)) else 0 for k in ("relaxed_rows", "dropped_rows", "unsolved",
                                                                      "failed")]
        return metrics.deviations(rec), last

    def nbytes(self) -> int:
        """Bytes this run holds: the engine's record and the series kept here (bounded: HISTORY_CAP periods,
        GUI_MAX_STEPS for the error series)."""
        return self.sim.record_nbytes() + sum(r.nbytes for r in (self._cons_t, self._cons, self._gaps))

    def lengths(self) -> dict[str, int]:
        """Samples held per buffer (memory checks): the engine's record, the error series, a trail."""
        return {"record": len(self.sim.history("t")), "inputs": len(self.sim.history("v")),
                "consensus": len(self._cons), "trail": min(len(self.sim.history("t")), TRAIL_CAP)}
