"""Imperfect communication (docs/NETWORK.md): a channel per directed link and what each receiver keeps.

Links are directed j -> i with A[i, j] > 0 (follower to follower) and L -> i with B[i] > 0 (the leader to a
pinned follower); the leader is sender index M. Arrays are link-first (E, ...): follower links first, then
the leader's. Each sampling period k every link carries one message: everything its sender broadcasts in
that period. It is lost (the channel), out of range (the robots farther apart than ``range`` at k) or
delivered, and a delivered message is used from period k + delay on. Every receiver keeps, per link, the
latest message it has (its send period, hence its age) and dead-reckons the sender from it.

The channel: burst == 1 is independent (Bernoulli) loss with probability ``loss``; burst > 1 a two-state
Gilbert-Elliott chain (Good: delivered, Bad: lost) with P(Bad -> Good) = 1 / burst, so that runs of losses
have mean length ``burst``, and P(Good -> Bad) = loss / (burst (1 - loss)), so that the stationary loss is
``loss``; the chain starts in its stationary distribution. One numpy Generator seeded by ``seed`` draws all
links' states, one vector a period: the same seed gives the same run.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

from .model import unicycle_step
from .network_kernels import link_csr, spanning_tree


def links(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The directed links (src (E,), dst (E,), weight (E,)): follower links (A[i, j] > 0: j -> i, row-major
    in i) first, then leader -> i for B[i] > 0; the leader is sender M."""
    M = len(B)
    rows, cols = np.nonzero(A)
    b = np.asarray(B)
    pins = np.flatnonzero(b > 0)
    src = np.concatenate([cols, np.full(len(pins), M)]).astype(np.int64)
    dst = np.concatenate([rows, pins]).astype(np.int64)
    w = np.concatenate([A[rows, cols], b[pins]])        # float, as the scenario's A
    return src, dst, w


def chain(loss: float, burst: float) -> tuple[float, float]:
    """Gilbert-Elliott transition probabilities (P(Good -> Bad), P(Bad -> Good)) with stationary loss
    ``loss`` and mean loss-run length ``burst`` (> 1) periods."""
    r = 1.0 / burst
    return loss * r / (1.0 - loss), r


class Channel:
    """The loss process of n links: ``draw()`` gives one period's lost flags (n,) bool."""

    def __init__(self, n: int, loss: float, burst: float, seed: int):
        self.n = n
        self.rng = np.random.default_rng(seed)
        self.bad: np.ndarray | None = None     # the chain's state (None: not started)
        self.set(loss, burst)

    def set(self, loss: float, burst: float) -> None:
        """New loss and burst (a live change): the chain keeps its state and goes on from it."""
        self.loss, self.burst = float(loss), float(burst)
        self.bernoulli = self.burst == 1.0
        self.p_gb, self.p_bg = (self.loss, 1.0 - self.loss) if self.bernoulli else chain(self.loss, self.burst)

    def draw(self) -> np.ndarray:
        """The next period's lost flags (n,) bool."""
        u = self.rng.random(self.n)
        if self.bernoulli or self.bad is None:       # a change of links sets bad to None
            bad = u < self.loss                       # independent, or the chain's stationary start
        else:
            bad = np.where(self.bad, u < 1.0 - self.p_bg, u < self.p_gb)
        self.bad = bad
        return bad


def message_rows(log: list[tuple], M: int):
    """Rows of a Network's per-period log (``keep_log``): per period k and link, (period, sender, receiver,
    delivered 0/1, out_of_range 0/1, age in periods of the message the receiver uses at k (0: fresh),
    in_use 0/1: the sender is known, docs/NETWORK.md "Bounded belief"); robots named L, R1..RM."""
    name = np.array([f"R{i + 1}" for i in range(M)] + ["L"], dtype=object)
    for k, src, dst, deliv, oor, age, known in log:
        yield from zip([k] * len(src), name[src], name[dst], deliv.astype(int).tolist(), oor.astype(int).tolist(),
                       age.tolist(), known.astype(int).tolist(), strict=True)


def run_lengths(lost: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in each row of lost (n, K) bool (concatenated), for tests and reports."""
    lost = np.atleast_2d(lost) != 0
    pad = np.full((lost.shape[0], 1), False)
    x = np.hstack([pad, lost, pad])
    before, after = x[:, :-1].ravel(), x[:, 1:].ravel()   # a step False -> True starts a run, True -> False ends it
    return np.flatnonzero(before > after) - np.flatnonzero(before < after)


@dataclass
class Received:
    """What the receivers have this period, per link (E,): fresh (the period's own message, delay 0),
    age (periods since the message used was sent; 0 when fresh), and from the latest message the sender's
    dead-reckoned pose now (E, 3) [x, y, theta], its latest known inputs v (E,) m/s and omega (E,) rad/s,
    and its last received heading plan aligned to now (E, N) rad/s (shifted by the age, held at its end)."""
    fresh: np.ndarray
    age: np.ndarray
    pose: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    plan: np.ndarray
    known: np.ndarray | None = None     # (E,) bool: the sender is in use (Network.known)


class Network:
    """The links, their channel, the receivers' memory and the counts of one run (owned by the Controller).

    Per period: ``receive(P, v_prev, omega_prev)`` before the controller solves, ``send(omega, v, plan,
    v_L, omega_L)`` after, with the inputs each robot applies over the period and its final heading plan.
    """

    rec_deliv: np.ndarray       # (delay + 1, E) bool: the ring's delivered flags (configure)

    def __init__(self, spec, sc):
        self.k = 0                  # periods since the network began
        self.M, self.N, self.T = sc.M, sc.N, sc.T
        self._sent = np.zeros((sc.M + 1, sc.M), dtype=np.int64)       # [sender, receiver], over the run
        self._delivered = np.zeros_like(self._sent)
        self.out_of_range = 0
        self.max_age = 0
        self.periods_without_tree = 0
        self.spanning_tree = True       # of the links that carried this period's messages
        self.channel = Channel(0, spec.loss, spec.burst, spec.seed)    # configure gives it its links
        self.spec = spec
        # no links and no delay yet (-1): the first configure sets the links, the memory and the ring
        self.src = self.dst = self.link_sent = self.link_delivered = np.zeros(0, dtype=np.int64)
        self.delay = -1
        self.keep_log = False       # keep the per-period log (message_rows); the owner of a whole run sets it
        self.log: list[tuple] = []
        self.configure(spec, sc)

    # -- set-up and live changes --------------------------------------------------------------------
    def configure(self, spec, sc) -> None:
        """Take a (possibly live-changed) network section and graph. A changed graph starts the receivers'
        memory afresh at the next period; a changed delay drops the messages in flight; a changed seed
        starts a new Generator; loss and burst go on from the chain's state."""
        src, dst, w = links(sc.A, sc.B)
        if self.delay < 0 or not (np.array_equal(src, self.src) and np.array_equal(dst, self.dst)):
            self._flush()
            self.src, self.dst = src, dst
            self.link_sent, self.link_delivered = np.zeros(len(src), dtype=np.int64), np.zeros(len(src), dtype=np.int64)
            self.follower = src < self.M
            self.mem_k: np.ndarray | None = None     # the receivers' memory; None: starts at the next receive
            self.channel.n, self.channel.bad = len(src), None
            self.last_delivered = np.full(len(src), True)      # before its first period every link reads up
        self.w = w
        E, M = len(src), self.M
        self.gather = csr_matrix((w, (dst, np.arange(E))), shape=(M, E))           # sum over links into i
        self.gather_f = self.gather[:, np.flatnonzero(self.follower)]
        if spec.seed != self.spec.seed:
            self.channel.rng = np.random.default_rng(spec.seed)
            self.channel.bad = None
        self.channel.set(spec.loss, spec.burst)
        if spec.delay != self.delay or self.rec_deliv.shape[1] != E:
            # ring of the senders' records, by send period (slot k % (delay + 1)); a slot not written since
            # this reset delivers nothing: no message sent before it arrives after it
            self.delay = int(spec.delay)
            R = self.delay + 1
            self.rec_pose = np.zeros((R, M + 1, 3))
            self.rec_v = np.zeros((R, M + 1))
            self.rec_w = np.zeros((R, M + 1))
            self.rec_plan = np.zeros((R, M + 1, self.N))
            self.rec_deliv = np.zeros((R, E), dtype=bool)
        self.range = spec.range
        self.stale_after = int(spec.stale_after)
        self.spec = spec

    def _start_memory(self, P, v_prev, omega_prev) -> None:
        """Before any message: each receiver knows its neighbours' current pose and held inputs (at t = 0
        the design's start poses, at rest: common knowledge), as a message of age 0."""
        s = self.src
        self.mem_k = np.full(len(s), self.k)
        self.mem_pose = P[s].copy()
        self.mem_v = v_prev[s].copy()
        self.mem_w = omega_prev[s].copy()
        self.mem_plan = np.repeat(self.mem_w[:, None], self.N, axis=1)
        self.heard = np.zeros(len(s), dtype=bool)     # per link: a message was ever delivered into the memory

    # -- one period -----------------------------------------------------------------------------------
    def receive(self, P: np.ndarray, v_prev: np.ndarray, omega_prev: np.ndarray) -> Received:
        """This period's messages: P (M+1, 3) the true poses now (leader last), v_prev and omega_prev
        (M+1,) the inputs applied over the last period (the held inputs every message carries)."""
        if self.mem_k is None:
            self._start_memory(P, v_prev, omega_prev)
        assert self.mem_k is not None
        k, d, src, dst = self.k, self.delay, self.src, self.dst
        slot = k % (d + 1)
        self.rec_pose[slot] = P
        self.nb: tuple | None = None        # the compiled rounds' CSR of this period (Neighbours), not built yet
        lost = self.channel.draw()
        if self.range is not None:
            gap = P[src, :2] - P[dst, :2]
            near = np.hypot(gap[:, 0], gap[:, 1]) <= self.range
            self.out_of_range += int((~near).sum())
            deliv = ~lost & near
        else:
            deliv = ~lost
        self.rec_deliv[slot] = deliv
        self.last_delivered = deliv
        self.link_sent += 1
        self.link_delivered += deliv
        self.spanning_tree = self._tree(deliv)
        self.periods_without_tree += not self.spanning_tree
        if d == 0:
            fresh = deliv
        else:
            fresh = np.zeros(len(src), dtype=bool)
            old = (k - d) % (d + 1)                           # messages sent d periods ago arrive now
            a = self.rec_deliv[old]
            j = src[a]
            self.mem_k[a] = k - d
            self.heard[a] = True
            self.mem_pose[a] = self.rec_pose[old, j]
            self.mem_v[a] = self.rec_v[old, j]
            self.mem_w[a] = self.rec_w[old, j]
            self.mem_plan[a] = self.rec_plan[old, j]
        self.fresh = fresh
        age = np.where(fresh, 0, k - self.mem_k)
        if len(age):
            self.max_age = max(self.max_age, int(age.max()))
        # dead reckoning: the latest pose moved on with the latest inputs held over the age (exact arcs)
        if fresh.all():               # every message fresh (the same numbers without the arithmetic)
            pose, plan = P[src], self.mem_plan.copy()
        else:
            pose = unicycle_step(self.mem_pose, self.mem_v, self.mem_w, self.T * age)
            pose[fresh] = P[src[fresh]]
            idx = np.minimum(age[:, None] + np.arange(self.N), self.N - 1)
            plan = self.mem_plan[np.arange(len(idx))[:, None], idx]
        # bounded belief: a follower sender silent for more than stale_after periods is unknown (its term
        # leaves the receiver's sums: in_use); the leader's twist is commanded, no transient: never bounded;
        # a sender never heard yet is known from the design (its start pose, at rest)
        self.known = (age <= self.stale_after) | ~self.follower | ~self.heard
        self.use = self._in_use()
        if self.keep_log:
            oor = ~near if self.range is not None else np.zeros_like(deliv)
            self.log.append((k, src, dst, deliv.copy(), oor, age.copy(), self.known.copy()))
        return Received(fresh=fresh, age=age, pose=pose, v=self.mem_v.copy(), omega=self.mem_w.copy(), plan=plan,
                        known=self.known)

    def send(self, omega: np.ndarray, v: np.ndarray, plan: np.ndarray, v_L: float, omega_L: float) -> None:
        """Close the period: the inputs (M,) each follower applies over it and its final heading plan
        (M, N) complete its message of this period (the leader's: its twist); then the next period."""
        slot = self.k % (self.delay + 1)
        self.rec_v[slot, :-1], self.rec_v[slot, -1] = v, v_L
        self.rec_w[slot, :-1], self.rec_w[slot, -1] = omega, omega_L
        self.rec_plan[slot, :-1], self.rec_plan[slot, -1] = plan, omega_L
        # this period's delivered messages are the latest (fresh: delay 0; with a delay nothing is fresh)
        assert self.mem_k is not None
        a = np.flatnonzero(self.fresh)
        j = self.src[a]
        self.mem_k[a] = self.k
        self.heard[a] = True
        self.mem_pose[a] = self.rec_pose[slot, j]
        self.mem_v[a] = self.rec_v[slot, j]
        self.mem_w[a] = self.rec_w[slot, j]
        self.mem_plan[a] = self.rec_plan[slot, j]
        self.k += 1

    def applied(self, v: np.ndarray) -> None:
        """The speeds (M,) m/s the followers really applied over the period just closed (the safety filter
        changed some after ``send``): that period's messages carry them."""
        slot = (self.k - 1) % (self.delay + 1)
        self.rec_v[slot, :-1] = v
        # the fresh messages of that period (none with a delay; none either if the links changed since)
        a = np.flatnonzero(self.fresh & (self.mem_k == self.k - 1))
        self.mem_v[a] = self.rec_v[slot, self.src[a]]

    def _in_use(self):
        """This period's weights over the links in use, when some sender is unknown (older than
        stale_after: its term leaves the sums, as a failed sender's does): (gather (M, E), its follower
        columns (M, E_f), the row sums (M,): the diagonal of F over the links in use); None: all in use."""
        if self.known.all():
            return None
        w = np.where(self.known, self.w, 0.0)
        g = csr_matrix((w, (self.dst, np.arange(len(w)))), shape=(self.M, len(w)))
        return g, g[:, np.flatnonzero(self.follower)], np.asarray(g.sum(axis=1)).ravel()

    def neighbours(self, stale: np.ndarray) -> Neighbours:
        """The neighbour term of the coordination rounds (Neighbours), stale (E_f, q) the follower links'
        estimates, fixed over the rounds, over the links in use this period (``use``)."""
        return Neighbours(self, stale)

    def _tree(self, up: np.ndarray) -> bool:
        """Whether the links up this period contain a directed spanning tree rooted at the leader."""
        return bool(spanning_tree(self.src, self.dst, up, self.M))

    def _flush(self) -> None:
        """Move the per-link counts into the [sender, receiver] matrices (before the links change)."""
        self._sent[self.src, self.dst] += self.link_sent
        self._delivered[self.src, self.dst] += self.link_delivered
        self.link_sent[:] = 0
        self.link_delivered[:] = 0

    @property
    def sent(self) -> np.ndarray:
        """Messages sent (M+1, M) int [sender, receiver] over the run (the leader is sender M)."""
        self._flush()
        return self._sent

    @property
    def delivered(self) -> np.ndarray:
        """Messages delivered (M+1, M) int [sender, receiver] over the run."""
        self._flush()
        return self._delivered

    # -- reports --------------------------------------------------------------------------------------
    def stats(self) -> dict:
        """Counts over the run: sent, delivered, lost (channel or range), lost_fraction, out_of_range,
        max_age (periods), time_without_spanning_tree (s), periods."""
        self._flush()
        sent, deliv = int(self._sent.sum()), int(self._delivered.sum())
        return {"sent": sent, "delivered": deliv, "lost": sent - deliv,
                "lost_fraction": (sent - deliv) / sent if sent else 0.0,
                "out_of_range": self.out_of_range, "max_age": self.max_age,
                "time_without_spanning_tree": self.periods_without_tree * self.T, "periods": self.k}

    def link_rows(self) -> list[tuple[str, str, int, int, int]]:
        """Per link that carried messages: (sender, receiver, sent, delivered, lost); robots named L, R1..RM."""
        sent, deliv = self.sent, self.delivered
        name = [f"R{i + 1}" for i in range(self.M)] + ["L"]
        return [(name[a], name[b], int(sent[a, b]), int(deliv[a, b]), int(sent[a, b] - deliv[a, b]))
                for a, b in np.argwhere(sent)]


class Neighbours:
    """The neighbour term of one period's coordination rounds: Y (M, q) -> sum over the follower links
    j -> i in use of a_ij * (Y_j if the link's message is fresh, else stale (E_f, q)); ``csr`` the same sum
    for the compiled rounds (core.network_kernels): column j for a fresh link, M + (its follower index)
    for a stale one."""

    def __init__(self, net: Network, stale: np.ndarray):
        fl = net.follower
        self.g = net.gather_f if net.use is None else net.use[1]
        self.stale = np.ascontiguousarray(stale)
        if net.nb is None:          # once a period, for both subsystems
            fresh, src = net.fresh[fl], net.src[fl]
            w = np.where(net.known[fl], net.w[fl], 0.0)
            col = np.where(fresh, src, net.M + np.arange(len(src)))
            net.nb = fresh[:, None], src, link_csr(net.dst[fl], col, w, net.M)
        self.fresh, self.src, self.csr = net.nb

    def __call__(self, Y: np.ndarray) -> np.ndarray:
        return self.g @ np.where(self.fresh, Y[self.src], self.stale)
