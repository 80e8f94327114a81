"""What a user needs to know about a design before running it.

- spanning tree rooted at the leader (else F is singular and the group may sit away from the leader);
- eigenvalues of F;
- the spectral radius of the linearised, unconstrained heading loop (subsystem 1) under the chosen
  scheme and weights: >= 1 means the distributed loop diverges;
- for 'exchange', the spectral radius of the Jacobi plan iteration (< 1: the rounds converge);
- the lateral decay rate alpha |omega_L| in 1/s (zero: Assumption 1 violated, z3 errors never decay).
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .graph import f_eigenvalues, hops_from_leader, unreachable_followers
from .network_analysis import range_sentences
from .safety_report import design_warnings
from .topo import plan_levels

DENSE_LIMIT = 300
# A radius this close to 1 is 1: without a spanning tree F has an eigenvalue 0 and the heading loop one
# eigenvalue 1, which the eigensolver returns as 1 +- 1e-8 (measured 1.0000000098 on the paper's graph
# with B = 0); reading that as "> 1, diverges, raise R" blamed the weights for what the graph does.
MARGINAL_TOL = 1e-6


@dataclass
class Analysis:
    """A design's properties before running it (see the module docstring); followers numbered 1..M."""
    spanning_tree: bool
    unreachable: list[int]              # followers 1..M the leader cannot reach
    f_eigenvalues: list[complex] | None
    heading_loop_spectral_radius: float | None
    exchange_iteration_radius: float | None
    lateral_decay_rate: float           # alpha |omega_L|, 1/s
    transient_gain: float = 1.0         # peak heading-error growth of the linearised loop (>= 10: string-unstable)
    max_hops: int = 1                   # longest shortest path leader -> follower (exchange needs >= this many rounds)
    max_rounds: int = 200
    topological: bool = False           # coordination.order puts the followers in topological order (core.topo)
    origin_distance: float = 0.0        # m, farthest start from the transform's origin (frame 'world')
    safety_warnings: list[str] = field(default_factory=list)   # core.safety_report.design_warnings
    network: list[str] = field(default_factory=list)   # sentences on an imperfect network (network_sentences)

    def as_dict(self) -> dict:
        """The fields for summary.json; eigenvalues as [real, imag] pairs (None when not computed)."""
        return {
            "spanning_tree": self.spanning_tree,
            "unreachable_followers": self.unreachable,
            "f_eigenvalues": None if self.f_eigenvalues is None else
            [[float(np.real(e)), float(np.imag(e))] for e in self.f_eigenvalues],
            "heading_loop_spectral_radius": self.heading_loop_spectral_radius,
            "exchange_iteration_radius": self.exchange_iteration_radius,
            "lateral_decay_rate": self.lateral_decay_rate,
            "transient_gain": self.transient_gain,
            "max_hops": self.max_hops,
        }

    def sentences(self, scheme: str) -> list[str]:
        """The analysis in words a student understands."""
        out = []
        if self.spanning_tree:
            out.append("Spanning tree: yes. The leader's information reaches every follower, so F is "
                       "invertible and zero consensus error means the formation is where it should be.")
        else:
            names = ", ".join(f"R{i}" for i in self.unreachable)
            out.append(f"Spanning tree: NO. The leader cannot reach {names}: no path of arrows leads from the "
                       "leader to them. F is singular, so their consensus errors can vanish while they sit "
                       "away from the leader. Pin one of them to the leader (B) or add an edge from a "
                       "reachable follower.")
        rho = self.heading_loop_spectral_radius
        if rho is None or not np.isfinite(rho):
            out.append("Heading loop: not analysed (the eigenvalue computation did not converge).")
        elif rho > 1 + MARGINAL_TOL:
            fix = ("Use 'exchange', or raise R (smoother increments)." if scheme != "exchange"
                   else "Raise R (smoother increments) or change the graph.")
            out.append(f"Heading loop: spectral radius {rho:.3f} > 1 under '{scheme}'. This design DIVERGES: "
                       "each robot's guess of its neighbours' turning is wrong enough to amplify errors. " + fix)
        elif rho >= 1 - MARGINAL_TOL:
            why = (" because the leader cannot reach some followers: their common heading offset is never "
                   "corrected" if not self.spanning_tree else "")
            out.append(f"Heading loop: spectral radius 1 (marginal){why}. Some heading errors never decay.")
        else:
            out.append(f"Heading loop: spectral radius {rho:.3f} < 1 under '{scheme}': the headings converge "
                       f"(near the goal, errors shrink by a factor of about {rho:.3f} per step).")
        g = self.transient_gain
        if rho is not None and rho < 1 and g >= 10:
            out.append(f"String stability: NO. A heading error at the front grows {g:.3g}-fold as it passes down "
                       "the graph before it decays (long chains amplify). With the input limits such a design "
                       "can still diverge. Use 'exchange', raise R, or shorten the chains.")
        elif rho is not None and rho < 1 and g >= 2:
            out.append(f"String stability: errors grow up to {g:.3g}-fold while passing down the graph before "
                       "they decay.")
        if (self.exchange_iteration_radius is not None and scheme == "exchange"
                and self.max_hops <= self.max_rounds):
            j = self.exchange_iteration_radius
            out.append(f"Plan exchange: iteration radius {j:.3f} ({'converges' if j < 1 else 'may not settle'}"
                       " within a period).")
        if scheme == "exchange" and self.topological:
            out.append(f"Plan exchange in topological order: one pass from the leader makes the plans consistent "
                       f"whatever the depth (here {self.max_hops} hops), and one round checks it.")
        elif scheme == "exchange" and self.max_hops > self.max_rounds:
            out.append(f"Plan exchange: information needs {self.max_hops} hops to reach the farthest follower, "
                       f"but at most {self.max_rounds} rounds run per period: plans stay inconsistent and "
                       "the far end behaves like 'hold'. Raise max_rounds (each round costs time), use a "
                       "shallower graph (a tree instead of a chain) or, on an acyclic graph, set "
                       "coordination.order to 'auto' (one pass in topological order).")
        elif scheme == "exchange" and self.max_hops >= 20:
            out.append(f"Plan exchange: the farthest follower is {self.max_hops} hops from the leader, so each "
                       f"period needs at least {self.max_hops} communication rounds.")
        if self.origin_distance > 20.0:
            out.append(f"Frame: the robots start {self.origin_distance:.0f} m from the world origin. The "
                       "transform (7) uses absolute coordinates, so far from the origin its errors are large "
                       "and the limits may be violated; set the transform frame to 'leader_start'.")
        if self.lateral_decay_rate == 0:
            out.append("Lateral errors: the leader does not turn (omega_L = 0, Assumption 1 violated). The z3 "
                       "errors are not controllable and never change: the formation cannot form sideways.")
        else:
            out.append(f"Lateral errors: they decay at about {self.lateral_decay_rate:.3g} 1/s (alpha |omega_L|), "
                       f"a time constant of {1 / self.lateral_decay_rate:.3g} s; the MPC does not speed this up.")
        return out + self.network + self.safety_warnings


def _heading_gains(sc):
    N, Nu, T = sc.N, sc.Nu, sc.T
    m = np.arange(N)[:, None]
    l = np.arange(Nu)[None, :]
    Lam = np.maximum(m - l + 1, 0).astype(float)
    f = np.diag(sc.F)
    S = T * f[:, None, None] * Lam[None]                               # (M, N, Nu)
    Hh = sc.Q * np.einsum("bni,bnj->bij", S, S) + sc.R * np.eye(Nu)
    K = np.linalg.solve(Hh, sc.Q * np.transpose(S, (0, 2, 1)))         # (M, Nu, N): du = -K e_free
    mv = np.arange(1, N + 1, dtype=float)
    g1 = K.sum(axis=2)                                                 # K 1
    g2 = T * K @ mv                                                    # T K m
    KL = T * K @ Lam                                                   # (M, Nu, Nu)
    return g1, g2, KL


def heading_loop(sc) -> tuple[float | None, float | None]:
    """(closed-loop spectral radius, exchange Jacobi radius) of the linearised heading loop.

    State per robot: theta_i - theta_L and omega_i(k-1) - omega_L. Robot i's update reads only its
    in-neighbours, so in an order of the graph's strongly connected components the closed-loop matrix
    is block triangular: its spectrum is the union of the components' spectra. Trees and chains are
    all singletons (exact and instant for any M); a component is analysed densely up to DENSE_LIMIT
    robots, with ARPACK beyond.
    """
    from scipy.sparse.csgraph import connected_components

    g1, g2, KL = _heading_gains(sc)
    n_comp, label = connected_components(sp.csr_matrix(sc.A.T), directed=True, connection="strong")
    rho, jac = 0.0, (0.0 if sc.scheme == "exchange" else None)
    for c in range(n_comp):
        idx = np.flatnonzero(label == c)
        r, j = _component(sc, idx, g1[idx], g2[idx], KL[idx])
        if r is None:
            return None, None
        rho = max(rho, r)
        if jac is not None:
            jac = max(jac, j)
    return rho, jac


def _component(sc, idx, g1, g2, KL):
    M, Nu, T = len(idx), sc.Nu, sc.T
    A = sc.A[np.ix_(idx, idx)]
    F = sc.F[np.ix_(idx, idx)]            # diagonal keeps the in-degree from outside the component
    G = np.diag(np.diag(F)) if sc.scheme == "drop" else F
    rows = np.arange(M * Nu)
    cols = np.repeat(np.arange(M), Nu)
    D1 = sp.csr_matrix((g1.ravel(), (rows, cols)), shape=(M * Nu, M))
    D2 = sp.csr_matrix((g2.ravel(), (rows, cols)), shape=(M * Nu, M))
    E = sp.csr_matrix((np.ones(M), (np.arange(M), np.arange(M) * Nu)), shape=(M, M * Nu))
    Fs, Gs = sp.csr_matrix(F), sp.csr_matrix(G)
    solve, jac = None, 0.0
    if sc.scheme == "exchange" and A.any():
        J = sp.block_diag(list(KL), format="csr") @ sp.kron(sp.csr_matrix(A), sp.eye(Nu), format="csr")
        jac = _radius(J)
        solve = spla.factorized((sp.eye(M * Nu) - J).tocsc())
    if M > DENSE_LIMIT:
        return _sparse_closed_loop(M, E, D1, D2, Fs, Gs, solve, T), jac
    if solve is not None:
        Gth = E @ np.column_stack([solve(c) for c in (D1 @ Fs).toarray().T])
        Gw = E @ np.column_stack([solve(c) for c in (D2 @ Gs).toarray().T])
    else:
        Gth = (E @ D1 @ Fs).toarray()
        Gw = (E @ D2 @ Gs).toarray()
    I = np.eye(M)
    Acl = np.block([[I - T * Gth, T * (I - Gw)], [-Gth, I - Gw]])
    return float(np.abs(np.linalg.eigvals(Acl)).max()), jac


def _radius(Msp) -> float:
    n = Msp.shape[0]
    if n <= 2 * DENSE_LIMIT:
        return float(np.abs(np.linalg.eigvals(Msp.toarray())).max()) if n else 0.0
    try:
        ev = spla.eigs(Msp, k=1, which="LM", return_eigenvectors=False, maxiter=5000, tol=1e-8)
        return float(np.abs(ev).max())
    except Exception:
        return float("nan")


def _sparse_closed_loop(M, E, D1, D2, Fs, Gs, solve, T):
    def gain(D, X, v):
        u = D @ (X @ v)
        if solve is not None:
            u = solve(u)
        return E @ u

    def mv(x):
        th, w = x[:M], x[M:]
        wn = w - gain(D1, Fs, th) - gain(D2, Gs, w)
        return np.concatenate([th + T * wn, wn])

    op = spla.LinearOperator((2 * M, 2 * M), matvec=mv, dtype=float)
    try:
        ev = spla.eigs(op, k=1, which="LM", return_eigenvectors=False, maxiter=5000, tol=1e-8)
        return float(np.abs(ev).max())
    except Exception:
        return None


def closed_loop_operator(sc):
    """x(k+1) = Acl x(k) of the linearised heading loop for the whole graph, as a function on (2M,)
    vectors [theta - theta_L, omega(k-1) - omega_L] (sparse; any M)."""
    M, Nu, T = sc.M, sc.Nu, sc.T
    g1, g2, KL = _heading_gains(sc)
    G = np.diag(np.diag(sc.F)) if sc.scheme == "drop" else sc.F
    rows = np.arange(M * Nu)
    cols = np.repeat(np.arange(M), Nu)
    D1 = sp.csr_matrix((g1.ravel(), (rows, cols)), shape=(M * Nu, M)) @ sp.csr_matrix(sc.F)
    D2 = sp.csr_matrix((g2.ravel(), (rows, cols)), shape=(M * Nu, M)) @ sp.csr_matrix(G)
    first = np.arange(M) * Nu
    solve = None
    if sc.scheme == "exchange" and sc.A.any():
        J = sp.block_diag(list(KL), format="csr") @ sp.kron(sp.csr_matrix(sc.A), sp.eye(Nu), format="csr")
        solve = spla.factorized((sp.eye(M * Nu) - J).tocsc())

    def step(x):
        th, w = x[:M], x[M:]
        u = D1 @ th + D2 @ w
        if solve is not None:
            u = solve(u)
        wn = w - u[first]
        return np.concatenate([th + T * wn, wn])
    return step


def transient_gain(sc, steps: int | None = None) -> float:
    """Largest growth max_k |theta(k)|_inf / |theta(0)|_inf of the linearised heading loop over a run, from a
    unit heading error at each pinned follower (the front of the formation) and from a spread one.
    Far above 1 means disturbances grow as they pass down the graph (string instability) even when
    the spectral radius is below 1; with input limits such a design can still diverge."""
    M = sc.M
    step = closed_loop_operator(sc)
    K = min(steps or sc.steps, 600)
    starts = [np.eye(1, 2 * M, int(i)).ravel() for i in np.flatnonzero(sc.B > 0)[:4]]
    starts.append(np.concatenate([np.ones(M), np.zeros(M)]))
    worst = 1.0
    for x in starts:
        x0 = np.abs(x[:M]).max()
        for _ in range(K):
            x = step(x)
            g = np.abs(x[:M]).max() / x0
            if not np.isfinite(g) or g > 1e12:
                return float("inf")
            worst = max(worst, g)
    return float(worst)


def radius_sweep(sc, values, cancelled=None, field: str = "R") -> np.ndarray:
    """The heading loop's spectral radius (heading_loop) of the scenario with its field ('R', or 'Nu' for
    N_u) set to each of values, everything else unchanged, (len(values),); NaN where it cannot be computed.
    cancelled(): checked before each value, stops early (the rest stays NaN)."""
    from dataclasses import replace
    cast = int if field == "Nu" else float
    out = np.full(len(values), np.nan)
    for k, x in enumerate(values):
        if cancelled is not None and cancelled():
            break
        rho, _ = heading_loop(replace(sc, **{field: cast(x)}))
        out[k] = np.nan if rho is None else rho
    return out


def boundary_crossings(R_values, radii) -> list[float]:
    """Where a radius_sweep crosses 1 (the stability boundary), interpolated linearly in log R."""
    R = np.asarray(R_values, float)
    r = np.asarray(radii, float)
    ok = np.isfinite(r[:-1]) & np.isfinite(r[1:]) & ((r[:-1] - 1) * (r[1:] - 1) < 0)
    out = []
    for c in np.flatnonzero(ok):
        f = (1 - r[c]) / (r[c + 1] - r[c])
        out.append(float(np.exp(np.log(R[c]) + f * (np.log(R[c + 1]) - np.log(R[c])))))
    return out


def network_sentences(sc) -> list[str]:
    """What the network section means for this design, in words: loss, delay, and what the range does to
    the graph at the start and once the formation has its shape (leader at the centre, followers at their
    offsets)."""
    net = sc.network
    if net is None:
        return []
    out = []
    if net.loss > 0:
        how = "independently" if net.burst == 1 else f"in runs of {net.burst:g} periods on average"
        out.append(f"Network: each message is lost with probability {net.loss:g}, {how} (seed {net.seed}). A "
                   "robot that gets nothing from a neighbour uses the latest message it has, moved on by dead "
                   f"reckoning with the neighbour's last inputs, for at most {net.stale_after} periods "
                   f"({net.stale_after * sc.T:g} s); after that the neighbour is unknown (docs/NETWORK.md).")
    if net.delay > 0:
        txt = (f"Network: messages arrive {net.delay} period(s) late, so every neighbour is known "
               f"{net.delay * sc.T:g} s in the past and dead-reckoned to now.")
        if sc.scheme == "exchange":
            rho, _ = heading_loop(replace(sc, scheme="hold"))
            txt += (" Plans cannot be exchanged within a period: 'exchange' uses the neighbours' older plans, "
                    "which is close to 'hold'")
            if rho is not None and rho > 1 + MARGINAL_TOL:
                txt += (f", and under 'hold' this design's heading loop has spectral radius {rho:.3g} > 1: expect "
                        "it to DIVERGE (raise R).")
            else:
                txt += "."
        out.append(txt)
    if net.range is not None:
        out += range_sentences(sc, net.range, net.stale_after)
    return out


_LOOP_CACHE: OrderedDict[tuple, tuple[float | None, float | None, float]] = OrderedDict()
_LOOP_CACHE_SIZE = 256
_LOOP_LOCK = threading.Lock()


def _loop_key(sc) -> tuple:
    """What the heading loop's figures depend on: the graph, the MPC's weights and horizons, the period, the
    scheme and the run's length."""
    return (sc.A.tobytes(), sc.B.tobytes(), sc.A.shape, sc.N, sc.Nu, float(sc.T), np.asarray(sc.Q).tobytes(),
            np.asarray(sc.R).tobytes(), sc.scheme, int(sc.steps))


def loop_known(sc) -> bool:
    """Whether analyze(sc) would reuse cached heading-loop figures (it is then a matter of milliseconds)."""
    with _LOOP_LOCK:
        return _loop_key(sc) in _LOOP_CACHE


def remember(sc, an: Analysis) -> None:
    """Cache the heading-loop figures of an analysis of sc made elsewhere (another process)."""
    with _LOOP_LOCK:
        _LOOP_CACHE[_loop_key(sc)] = (an.heading_loop_spectral_radius, an.exchange_iteration_radius,
                                      an.transient_gain)
        while len(_LOOP_CACHE) > _LOOP_CACHE_SIZE:
            _LOOP_CACHE.popitem(last=False)


def _heading_figures(sc) -> tuple[float | None, float | None, float]:
    """(spectral radius, exchange radius, transient gain) of the heading loop, computed once per loop (see
    _loop_key), so dragging a slot or a start pose reuses them (issue 11)."""
    key = _loop_key(sc)
    with _LOOP_LOCK:
        hit = _LOOP_CACHE.get(key)
        if hit is not None:
            _LOOP_CACHE.move_to_end(key)
            return hit
    rho, jac = heading_loop(sc)
    gain = transient_gain(sc) if rho is not None and rho < 1 else float("inf")
    with _LOOP_LOCK:
        _LOOP_CACHE[key] = (rho, jac, gain)
        while len(_LOOP_CACHE) > _LOOP_CACHE_SIZE:
            _LOOP_CACHE.popitem(last=False)
    return rho, jac, gain


def analyze(sc) -> Analysis:
    """Analyse a Scenario: graph (spanning tree, hops, F's eigenvalues), heading-loop stability, lateral decay."""
    unreach = unreachable_followers(sc.A, sc.B)
    ev = f_eigenvalues(sc.F)
    rho, jac, gain = _heading_figures(sc)
    return Analysis(
        spanning_tree=not unreach, unreachable=unreach,
        f_eigenvalues=None if ev is None else list(ev),
        heading_loop_spectral_radius=rho, exchange_iteration_radius=jac,
        lateral_decay_rate=float(sc.alpha * abs(sc.omega_L)),
        transient_gain=gain,
        max_hops=int(hops_from_leader(sc.A, sc.B).max()), max_rounds=sc.max_rounds,
        topological=plan_levels(getattr(sc, "order", None), sc.A) is not None,
        origin_distance=float(np.abs(np.vstack([sc.poses[:, :2], sc.leader_pose[None, :2]])
                                     - sc.origin).max()),
        safety_warnings=design_warnings(sc),
        network=network_sentences(sc),
    )
