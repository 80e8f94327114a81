"""Imperfect communication (issue 15, docs/NETWORK.md): the channel model on its own, the receivers'
memory (delay, dead reckoning), the neutral case bit for bit, repeatability, the reports."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from app import cli
from app.outputs.files import links_csv, trajectory_csv
from core.analysis import analyze
from core.controller import Controller
from core.metrics import summarize
from core.model import unicycle_step
from core.network import Channel, Network, chain, links, run_lengths
from core.preset import Network as NetSpec
from core.preset import PresetError
from core.preset_io import parse_preset, read_preset
from core.scenario import Scenario, load_preset
from core.simulate import Simulation, reset_reason

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "presets"
PAPER = PRESETS / "paper-section-vi.json"


@pytest.fixture(scope="module")
def paper():
    return load_preset(PAPER)


def with_net(sc, duration=None, **net):
    ch = {"network": net}
    if duration is not None:
        ch["duration"] = duration
    return sc.with_preset_changes(**ch)


def run(sc):
    return Simulation(sc).run()


# ---------------------------------------------------------------- the channel model itself

def test_chain_has_the_requested_stationary_loss_and_run_length():
    for loss, burst in ((0.1, 4.0), (0.3, 2.5), (0.5, 10.0)):
        p_gb, p_bg = chain(loss, burst)
        assert p_gb / (p_gb + p_bg) == pytest.approx(loss)      # stationary P(Bad)
        assert 1.0 / p_bg == pytest.approx(burst)                # geometric run of Bad states


@pytest.mark.parametrize("loss,burst", [(0.3, 1.0), (0.3, 4.0), (0.1, 8.0), (0.5, 3.0)])
def test_channel_loss_fraction_and_runs_within_statistical_bounds(loss, burst):
    n, K = 400, 2500
    ch = Channel(n, loss, burst, seed=11)
    lost = np.array([ch.draw() for _ in range(K)]).T          # (links, periods)
    # variance of the mean of a two-state chain: p(1-p)/nK * (1 + rho)/(1 - rho), rho = 1 - p_gb - p_bg
    p_gb, p_bg = (loss, 1 - loss) if burst == 1 else chain(loss, burst)
    rho = 1 - p_gb - p_bg
    sd = math.sqrt(loss * (1 - loss) / (n * K) * (1 + rho) / (1 - rho))
    assert abs(lost.mean() - loss) < 5 * sd
    runs = run_lengths(lost)
    want = 1 / (1 - loss) if burst == 1 else burst            # Bernoulli runs are geometric with mean 1/(1-p)
    # runs are geometric: sd of the mean = sqrt(want (want - 1) / count)
    assert abs(runs.mean() - want) < 5 * math.sqrt(want * max(want - 1, 1e-9) / len(runs)) + 1e-9
    if burst > 1:                                            # longer runs than independent losses give
        assert runs.mean() > 1 / (1 - loss) + 0.5


def test_run_lengths_counts_runs_per_row():
    lost = np.array([[1, 1, 0, 1, 0, 0, 1, 1, 1], [0, 0, 0, 0, 0, 0, 0, 0, 1]], bool)
    assert sorted(run_lengths(lost).tolist()) == [1, 1, 2, 3]


def test_channel_is_repeatable_by_seed():
    a = [Channel(7, 0.3, 4.0, 5).draw() for _ in range(1)]
    b = [Channel(7, 0.3, 4.0, 5).draw() for _ in range(1)]
    assert np.array_equal(a, b)
    x, y, z = Channel(50, 0.3, 4.0, 5), Channel(50, 0.3, 4.0, 5), Channel(50, 0.3, 4.0, 6)
    dx = np.array([x.draw() for _ in range(100)])
    assert np.array_equal(dx, np.array([y.draw() for _ in range(100)]))
    assert not np.array_equal(dx, np.array([z.draw() for _ in range(100)]))


def test_links_are_the_graph_edges_and_the_pins(paper):
    src, dst, w = links(paper.A, paper.B)
    M = paper.M
    assert len(src) == int((paper.A > 0).sum() + (paper.B > 0).sum())
    for s, d, x in zip(src, dst, w, strict=True):
        assert x == (paper.B[d] if s == M else paper.A[d, s]) and x > 0


# ---------------------------------------------------------------- delay and memory

def _network(delay, loss=0.0):
    """The paper's graph with a Network of this delay and loss (a range far away keeps delay 0 and loss 0
    from being the neutral, perfect case)."""
    sc = load_preset(PAPER)
    return sc, Network(NetSpec(delay=delay, loss=loss, seed=3, range=1e5), sc)


@pytest.mark.parametrize("d", [0, 1, 2, 3])
def test_a_message_sent_at_k_is_used_at_k_plus_d(d):
    sc, net = _network(d)
    rng = np.random.default_rng(0)
    M, E = sc.M, len(net.src)
    sent = []
    for k in range(12):
        P = rng.normal(size=(M + 1, 3))            # arbitrary poses: which period's pose is used shows
        sent.append(P)
        got = net.receive(P, np.zeros(M + 1), np.zeros(M + 1))   # inputs 0: dead reckoning moves nothing
        if d == 0:
            assert got.fresh.all() and (got.age == 0).all()
            assert np.array_equal(got.pose, P[net.src])
        elif k >= d:
            assert not got.fresh.any() and (got.age == d).all()
            assert np.allclose(got.pose, sent[k - d][net.src], atol=1e-15)
        else:                                      # nothing has arrived yet: the start, known to all
            assert (got.age == k).all()
            assert np.allclose(got.pose, sent[0][net.src], atol=1e-15)
        net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.0, 0.0)
    assert net.stats()["max_age"] == d and E == len(net.dst)


def test_stale_message_is_dead_reckoned_with_the_senders_inputs():
    sc, net = _network(2)
    M = sc.M
    P0 = np.tile([1.0, 2.0, 0.3], (M + 1, 1))
    v, w = np.linspace(0.1, 0.5, M), np.linspace(-0.2, 0.3, M)
    net.receive(P0, np.zeros(M + 1), np.zeros(M + 1))
    net.send(w, v, np.zeros((M, sc.N)), 0.4, 0.2)
    net.receive(P0 + 5.0, np.zeros(M + 1), np.zeros(M + 1))                 # period 1
    net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.4, 0.2)
    # at period 2 the message of period 0 arrives: pose(0) moved on over 2 periods with (v(0), omega(0))
    got = net.receive(P0, np.zeros(M + 1), np.zeros(M + 1))
    vv, ww = np.r_[v, 0.4][net.src], np.r_[w, 0.2][net.src]
    assert (got.age == 2).all()
    assert np.allclose(got.pose, unicycle_step(P0[net.src], vv, ww, 2 * sc.T), atol=1e-14)


def test_lost_messages_keep_the_latest_and_its_age():
    sc, net = _network(0, loss=0.6)
    M = sc.M
    last = np.zeros(len(net.src), dtype=np.int64)
    for k in range(60):
        got = net.receive(np.full((M + 1, 3), float(k)), np.zeros(M + 1), np.zeros(M + 1))
        last = np.where(got.fresh, k, last)
        assert np.array_equal(got.age, k - last)
        assert np.allclose(got.pose[:, 0], last)               # the pose of the latest message received
        net.send(np.zeros(M), np.zeros(M), np.zeros((M, sc.N)), 0.0, 0.0)


# ---------------------------------------------------------------- the neutral case, bit for bit

@pytest.mark.parametrize("net", [None, {}, {"loss": 0.0, "delay": 0}, {"loss": 0, "burst": 5, "seed": 9}])
def test_neutral_network_takes_todays_path_bit_for_bit(paper, net):
    base = paper.with_preset_changes(duration=6.0)
    ref = trajectory_csv(run(base))
    sc = base if net is None else base.with_preset_changes(network=net)
    assert sc.network is None and Controller(sc).net is None        # the perfect path, not an equivalent one
    res = run(sc)
    assert res.network is None and "network" not in summarize(res)
    assert trajectory_csv(res) == ref


def test_everything_delivered_through_the_network_path_is_the_perfect_run(paper):
    """range far beyond the scene: the network path is active, every message arrives at once; the run is
    the perfect one (to rounding: the neighbour sums are taken over links)."""
    for scheme in ("exchange", "hold"):
        base = paper.with_preset_changes(duration=8.0, coordination={"scheme": scheme},
                                         mpc={"R": 1000.0} if scheme == "hold" else {})
        ref = run(base)
        res = run(base.with_preset_changes(network={"range": 1e5}))
        assert res.network["lost"] == 0 and res.network["max_age"] == 0
        assert np.allclose(res.poses, ref.poses, atol=1e-8, rtol=0)
        assert np.allclose(res.v, ref.v, atol=1e-7, rtol=0)


@pytest.mark.parametrize("frame", ["world", "leader_start"])
def test_drop_with_delay_one_is_the_perfect_drop_run(paper, frame):
    """'drop' predicts a neighbour as standing at its current xi, and a message one period old, dead-reckoned
    with the sender's inputs over that period, is its current pose exactly (the same arcs as the simulation).
    So with every message late by one period the run is the perfect 'drop' run, to rounding, in either frame
    (leader_start: the leader starts away from the origin, so the estimate must be shifted like the truth)."""
    base = paper.with_preset_changes(duration=10.0, coordination={"scheme": "drop"}, mpc={"R": 1000.0, "frame": frame})
    ref = run(base)
    res = run(base.with_preset_changes(network={"delay": 1}))
    assert res.network["max_age"] == 1 and res.network["lost"] == 0
    assert np.abs(res.poses - ref.poses).max() < 1e-11
    assert np.abs(res.v - ref.v).max() < 1e-11 and np.abs(res.omega - ref.omega).max() < 1e-11
    assert np.abs(res.poses[-1] - res.poses[0]).max() > 1.0            # the robots did move


@pytest.mark.parametrize("scheme", ["hold", "exchange"])
def test_stale_neighbours_are_predicted_from_their_dead_reckoned_pose_with_inputs_held(paper, scheme):
    """delay 1: at period k a receiver knows follower j by its message of k-1. Its heading prediction is
    omega_j(k-1) held ('hold') or j's plan of k-1 aligned to now: shifted one period, its last entry held
    ('exchange'); its xi prediction is j's pose of k-1 moved
    on one period with (v_j, omega_j)(k-1), transformed with j's offset and propagated N periods with those
    inputs held (docs/NETWORK.md). Checked against that rule computed here from the run's own record."""
    from core.model import propagate_xi_physical, transform
    sc = paper.with_preset_changes(duration=2.0, coordination={"scheme": scheme}, mpc={"R": 1000.0},
                                   network={"delay": 1})
    sim = Simulation(sc)
    net = sim.controller.net
    seen: list[np.ndarray] = []
    neighbours = net.neighbours
    net.neighbours = lambda stale: (seen.append(stale.copy()), neighbours(stale))[1]
    plans = []
    real_send = net.send

    def send(omega, v, plan, vL, wL):
        plans.append(plan.copy())
        return real_send(omega, v, plan, vL, wL)
    net.send = send
    res = sim.run()
    fl = net.src < sc.M
    j = net.src[fl]
    N, T, a = sc.N, sc.T, sc.alpha
    for k in range(2, res.steps):
        heading, lateral = seen[2 * k], seen[2 * k + 1]
        w, v = res.omega[k - 1, j], res.v[k - 1, j]
        want_h = (np.c_[plans[k - 1][j][:, 1:], plans[k - 1][j][:, -1:]] if scheme == "exchange"
                  else np.repeat(w[:, None], N, axis=1))
        assert np.allclose(heading, want_h, atol=1e-14, rtol=0), k
        P = unicycle_step(res.poses[k - 1, j], v, w, T)
        xi = transform(P, sc.offsets[j], a, 1.0)[:, 1:]
        want_l = propagate_xi_physical(xi, v, w, N, T, a, 1.0).reshape(len(j), 2 * N)
        assert np.allclose(lateral, want_l, atol=1e-12, rtol=0), k
    assert np.abs(seen[-1] - np.repeat(seen[-1][:, :2], N, axis=1)).max() > 1e-4   # the prediction moves


# ---------------------------------------------------------------- repeatability and counts in a run

def test_same_seed_same_csv_other_seed_different(paper):
    a = with_net(paper, 8.0, loss=0.3, burst=3.0, seed=1)
    t1, t2 = trajectory_csv(run(a)), trajectory_csv(run(a))
    assert t1 == t2
    t3 = trajectory_csv(run(with_net(paper, 8.0, loss=0.3, burst=3.0, seed=2)))
    assert t3 != t1


def test_counted_loss_fraction_on_a_long_run(paper):
    loss = 0.3
    res = run(with_net(paper, 60.0, loss=loss, seed=4, ))
    n = res.network
    assert n["sent"] == res.steps * 7 and n["sent"] == n["delivered"] + n["lost"]
    sd = math.sqrt(loss * (1 - loss) / n["sent"])
    assert abs(n["lost_fraction"] - loss) < 4 * sd
    assert n["max_age"] >= 1 and n["time_without_spanning_tree"] > 0
    rows = n["links"]
    assert len(rows) == 7 and sum(r[2] for r in rows) == n["sent"] and sum(r[4] for r in rows) == n["lost"]


def test_losses_change_the_run_and_it_stays_sane(paper):
    ref = run(paper.with_preset_changes(duration=10.0))
    res = run(with_net(paper, 10.0, loss=0.3, seed=7))
    assert not np.allclose(res.poses, ref.poses)
    assert np.isfinite(res.poses).all() and res.stopped is None


def test_delay_makes_exchange_behave_like_hold_and_rounds_collapse(paper):
    sc = with_net(paper, 5.0, delay=1)
    assert "spectral radius 1.65 > 1: expect it to DIVERGE" in " ".join(analyze(sc).network)
    assert "DIVERGE" not in " ".join(analyze(sc.with_preset_changes(mpc={"R": 1000.0})).network)
    res = run(sc)
    assert res.network["max_age"] == 1 and res.network["lost"] == 0
    # no plan can arrive within the period: the rounds stop as soon as the own plan is formed
    assert res.rounds[:, 0].max() <= 2


def test_range_cuts_links_and_the_spanning_tree(paper):
    sc = with_net(paper, 5.0, range=1.2)
    res = run(sc)
    n = res.network
    assert n["out_of_range"] > 0 and n["time_without_spanning_tree"] > 0 and n["lost"] == n["out_of_range"]
    words = " ".join(analyze(sc).sentences(sc.scheme))
    assert "R1->R4" in words and "R2->R5" in words and "do NOT contain a spanning tree" in words
    near = with_net(paper, 5.0, range=100.0)
    assert "every link is in range at the start" in " ".join(analyze(near).network)


# ---------------------------------------------------------------- the preset section

@pytest.mark.parametrize("net,field", [({"loss": 1.0}, "network.loss"), ({"loss": -0.1}, "network.loss"),
                                       ({"burst": 0.5}, "network.burst"), ({"delay": 1.5}, "network.delay"),
                                       ({"delay": -1}, "network.delay"), ({"range": 0}, "network.range"),
                                       ({"seed": "x"}, "network.seed"), ({"lose": 0.1}, "network.lose"),
                                       ({"loss": 0.9, "burst": 2.0}, "burst")])
def test_bad_network_section_names_the_field(net, field):
    data = json.loads(PAPER.read_text())
    data["network"] = net
    with pytest.raises(PresetError) as e:
        parse_preset(data)
    assert any(field in ln for ln in e.value.errors), e.value.errors


def test_lossy_preset_round_trips_and_is_live_changeable(paper):
    p = read_preset(PRESETS / "paper-lossy.json")
    assert p.network is not None and not p.network.neutral
    lossy = Scenario.from_preset(p)
    assert reset_reason(paper, lossy) is None
    sim = Simulation(paper.with_preset_changes(duration=3.0))
    for _ in range(5):
        sim.step()
    sim.reconfigure(lossy.with_preset_changes(duration=3.0))
    assert sim.network is not None
    for _ in range(5):
        sim.step()
    assert sim.network.stats()["sent"] == 5 * 7
    sim.reconfigure(with_net(paper, 3.0, loss=0.1, delay=2, range=0.9, seed=3))     # delay, range, seed live
    sim.step()
    sim.reconfigure(paper.with_preset_changes(duration=3.0))                        # back to perfect
    assert sim.network is None
    while sim.step() is not None:
        pass
    assert sim.stopped is None


# ---------------------------------------------------------------- the command line

def test_cli_writes_network_summary_and_links_csv(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["run", str(PRESETS / "paper-lossy.json"), "--out", str(out), "--duration", "6"]) == 0
    text = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    n = s["network"]
    assert set(n) >= {"sent", "delivered", "lost", "lost_fraction", "max_age", "time_without_spanning_tree"}
    with (out / "links.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["sender", "receiver", "sent", "delivered", "lost"]
    assert sum(int(r["sent"]) for r in rows) == n["sent"] and sum(int(r["lost"]) for r in rows) == n["lost"]
    assert {(r["sender"], r["receiver"]) for r in rows} >= {("L", "R1"), ("R3", "R1")}
    assert "network:" in text and "links.csv" in text and f"{n['lost']} lost" in text
    # links.csv is one of the run's files: not overwritten without --force
    assert cli.main(["run", str(PRESETS / "paper-lossy.json"), "--out", str(out), "--duration", "6"]) == 2


def test_cli_perfect_run_writes_no_links_csv(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["run", str(PAPER), "--out", str(out), "--duration", "1"]) == 0
    assert not (out / "links.csv").exists() and "network" not in json.loads((out / "summary.json").read_text())
    assert "network:" not in capsys.readouterr().out


def test_cli_bad_network_exits_2_and_writes_nothing(tmp_path, capsys):
    data = json.loads(PAPER.read_text())
    data["network"] = {"loss": 2}
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    out = tmp_path / "out"
    assert cli.main(["run", str(bad), "--out", str(out)]) == 2
    assert "network.loss" in capsys.readouterr().err and not out.exists()


def test_links_csv_none_for_perfect(paper):
    assert links_csv(run(paper.with_preset_changes(duration=0.5))) is None
