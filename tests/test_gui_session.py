"""Session logic of the browser designer without a browser.

design_edits is tested as pure functions; Session is driven through its intent queue with a stand-in
client whose scene and gui are a real (unconnected) viser server's shared APIs.
"""
from __future__ import annotations

import contextlib
import json
import time
import types

import numpy as np
import pytest

import core
from app.gui import MATRIX_MAX
from app.gui import design_edits as gd
from app.gui import intents as it
from app.gui.panels.graph import row_labels
from core import PresetError
from core.limits import GUI_MAX_FOLLOWERS, GUI_MAX_STEPS, GUI_MAX_UPLOAD_BYTES


@pytest.fixture(scope="module")
def paper_preset():
    return core.read_preset(gd.DEFAULT_PRESET)


# ---------------------------------------------------------------------------------- design_edits

def test_toggle_edge_and_pin(paper_preset):
    p = paper_preset
    A = gd.adjacency(p)
    assert A[0, 2] == 1                      # R1 listens to R3 in Fig. 5
    q = gd.toggle_edge(p, 0, 2)
    assert gd.adjacency(q)[0, 2] == 0
    assert gd.adjacency(gd.toggle_edge(q, 0, 2))[0, 2] == 1
    with pytest.raises(PresetError):
        gd.toggle_edge(p, 1, 1)
    r = gd.toggle_pin(p, 0)
    assert list(r.graph.B) == [0, 0, 0, 0, 0]
    assert core.graph.unreachable_followers(gd.adjacency(r), np.array(r.graph.B)) == [1, 2, 3, 4, 5]
    # the original is untouched
    assert list(p.graph.B) == [1, 0, 0, 0, 0]


@pytest.mark.parametrize("kind", gd.TOPOLOGIES)
def test_topologies_have_spanning_tree(paper_preset, kind):
    q = gd.set_topology(paper_preset, kind)
    A, B = gd.adjacency(q), np.array(q.graph.B)
    assert core.graph.has_spanning_tree(A, B)
    assert np.all(np.diag(A) == 0)
    if kind == "Star":
        assert list(B) == [1] * 5 and A.sum() == 0
    if kind == "Chain":
        assert A.sum() == 4 and B.sum() == 1
    if kind == "Ring":
        assert A.sum() == 5 and A[0, 4] == 1
    if kind == "Complete":
        assert A.sum() == 20


def test_add_and_remove_follower(paper_preset):
    p = paper_preset
    q = gd.add_follower(p)
    assert len(q.followers) == 6
    A = gd.adjacency(q)
    assert A.shape == (6, 6) and A[5, 4] == 1 and q.graph.B[5] == 0
    assert core.graph.has_spanning_tree(A, np.array(q.graph.B))
    new = np.array(q.followers[5].offset)
    old = np.array([f.offset for f in p.followers])
    assert np.min(np.hypot(*(old - new).T)) > 0.1       # a distinct slot
    assert abs(np.hypot(*new) - 0.25) < 1e-9              # on the pattern's circle
    r = gd.remove_follower(q, 5)
    assert json.loads(r.to_json()) == json.loads(p.to_json())
    s = gd.remove_follower(p, 0)
    assert len(s.followers) == 4 and gd.adjacency(s).shape == (4, 4)
    one = p
    while len(one.followers) > 1:
        one = gd.remove_follower(one, 0)
    with pytest.raises(PresetError):
        gd.remove_follower(one, 0)


def test_set_field_validation(paper_preset):
    p = paper_preset
    assert gd.set_field(p, "mpc.R", 1000.0).mpc.R == 1000.0
    with pytest.raises(PresetError) as e:
        gd.set_field(p, "mpc.Nu", 5)
    assert any("Nu" in x for x in e.value.errors)
    with pytest.raises(PresetError) as e:
        gd.set_field(p, "duration", GUI_MAX_STEPS * p.mpc.T * 2)
    assert any(x.startswith("duration") for x in e.value.errors)
    with pytest.raises(PresetError):
        gd.set_field(p, "mpc.Q", -1.0)


def test_upload_limits(paper_preset):
    assert gd.json_equal(gd.parse_upload(paper_preset.to_json().encode()), paper_preset)
    with pytest.raises(PresetError) as e:
        gd.parse_upload(b" " * (GUI_MAX_UPLOAD_BYTES + 1))
    assert "upload limit" in e.value.errors[0]
    d = gd.to_dict(paper_preset)
    d["followers"] = d["followers"] * (GUI_MAX_FOLLOWERS // 5 + 1)
    M = len(d["followers"])
    d["graph"] = {"A": [[0] * M for _ in range(M)], "B": [1] * M}
    with pytest.raises(PresetError) as e:
        gd.parse_upload(json.dumps(d).encode())
    assert any(x.startswith("followers") for x in e.value.errors)
    with pytest.raises(PresetError):
        gd.parse_upload(b"{not json")


def test_bundled_presets_lists_only_valid_files(tmp_path, paper_preset):
    (tmp_path / "a.json").write_text(paper_preset.to_json())
    (tmp_path / "b.json").write_text("{broken")
    (tmp_path / "c.txt").write_text(paper_preset.to_json())
    got = gd.bundled_presets(tmp_path)
    assert [lbl for lbl, _ in got] == [paper_preset.name]
    assert gd.bundled_presets(tmp_path / "missing") == []
    assert any(path.name == "paper-section-vi.json" for _, path in gd.bundled_presets())


def test_new_slot_fills_the_largest_gap():
    s = gd.new_slot(np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]]))
    assert np.allclose(s, [0.0, -1.0], atol=1e-9)
    assert np.allclose(gd.new_slot(np.zeros((0, 2))), [0.0, 0.5])


def test_markdown_escape_and_filename():
    from app.gui import md_escape, safe_filename
    s = md_escape("<img src=x onerror=alert(1)> **bold** [link](http://x)")
    assert "<" not in s and "**" not in s and "](" not in s
    assert safe_filename("../../etc/passwd") == "etc-passwd.json"
    assert safe_filename("Paper, Section VI") == "Paper-Section-VI.json"
    assert safe_filename("///") == "formation.json"


# ---------------------------------------------------------------------------------- Session

class FakeClient:
    """Enough of viser.ClientHandle for a Session: the server's shared scene and gui."""

    def __init__(self, server, cid=0):
        self.scene = server.scene
        self.gui = server.gui
        self.client_id = cid
        self.camera = types.SimpleNamespace(image_width=1280, image_height=800, fov=0.5, position=(0, 0, 1),
                                            look_at=(0, 0, 0), up_direction=(0, 0, 1), wxyz=(1, 0, 0, 0))
        self.notes: list[tuple[str, str]] = []
        self.downloads: list[tuple[str, bytes]] = []
        self._server = server

    def add_notification(self, title, body, **kw):
        self.notes.append((title, body))

    def send_file_download(self, name, content, **kw):
        self.downloads.append((name, content))

    def atomic(self):
        return self._server.atomic()


@contextlib.contextmanager
def open_session(preset):
    """A Session of preset on a FakeClient of its own (unconnected) viser server; closed, and the server stopped,
    on leaving."""
    import viser

    from app.gui import Session
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    s = Session(types.SimpleNamespace(server=server), FakeClient(server), preset)
    try:
        yield s
    finally:
        s.close()
        server.stop()


@pytest.fixture()
def session(paper_preset):
    with open_session(paper_preset) as s:
        yield s


def _wait(pred, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    raise AssertionError("timeout")


def test_session_step_play_pause_reset(session):
    s = session
    p0 = s.poses.copy()
    s.post(it.Step())
    assert s.wait_idle()
    assert s.sim_k == 1 and abs(s.sim_t - 0.1) < 1e-12
    s.post(it.SetSpeed("max"))
    s.post(it.Play())
    _wait(lambda: s.sim_k >= 20)
    s.post(it.Pause())
    s.wait_idle()
    k = s.sim_k
    time.sleep(0.2)
    assert s.sim_k == k and not s.playing
    assert np.abs(s.poses - p0).max() > 1e-3
    assert len(s.sim.history("t")) == k + 1
    _wait(lambda: len(s.views.panels.plots.plots["e1"].data[0]) == k + 1, 5)   # all drawn (k < PLOT_POINTS)
    s.post(it.Reset())
    s.wait_idle()
    assert s.sim_k == 0 and np.allclose(s.poses, p0)
    assert not s.errors, s.errors


def test_session_live_change_keeps_running_and_structural_resets(session):
    s = session
    s.post(it.SetSpeed("max"))
    s.post(it.Play())
    _wait(lambda: s.sim_k >= 10)
    s.post(it.Pause())
    s.wait_idle()
    k = s.sim_k
    s.post(it.SetParam("mpc.R", "1000"))
    s.wait_idle()
    assert s.preset.mpc.R == 1000 and s.sim.scenario.R == 1000 and s.sim_k == k      # live
    s.post(it.SlotDrag(0, "end", (0.1, 0.4), time.perf_counter()))
    s.wait_idle()
    assert tuple(s.preset.followers[0].offset) == (0.1, 0.4) and s.sim_k == k
    assert np.allclose(s.sim.scenario.offsets[0], [0.1, 0.4])
    s.post(it.SetParam("mpc.N", 4))
    s.wait_idle()
    assert s.preset.mpc.N == 4 and s.sim_k == 0                                           # reset
    assert s.notifications[-1] == ("Run reset to t = 0", "N, N_u or T changed; press Play to run the new design.")


def test_session_refuses_invalid_values(session):
    s = session
    before = s.preset_json()
    s.post(it.SetParam("mpc.Nu", 7))
    s.post(it.SetParam("mpc.Q", "lots"))
    s.post(it.SetParam("mpc.T", -1))
    s.post(it.Upload("x.json", b"[1, 2]"))
    s.wait_idle()
    assert s.preset_json() == before
    titles = [t for t, _ in s.client.notes]
    assert "Refused: N_u" in titles and "Refused: Q" in titles and "Refused: T" in titles
    assert "Refused: x.json" in titles
    assert any("Nu" in b for t, b in s.client.notes if t == "Refused: N_u")
    assert not s.errors


def test_session_followers_graph_resize(session):
    s = session
    s.post(it.AddFollower())
    s.wait_idle()
    assert len(s.preset.followers) == 6
    assert len(s.views.scene.robots) == 6 and len(s.views.panels.graph.rows) == 6
    assert len(s.views.panels.plots.plots["e1"].data) == 8          # t, R1..R6, the shown-time line
    assert s.view.selected == 5
    s.post(it.RemoveSelected())
    s.wait_idle()
    assert len(s.preset.followers) == 5 and len(s.views.panels.graph.rows) == 5
    s.post(it.TogglePin(0))
    s.wait_idle()
    assert "R1, R2, R3, R4, R5" in s.spanning_text()
    s.post(it.SetTopology("Chain"))
    s.wait_idle()
    assert "yes" in s.spanning_text()


def test_session_save_load_round_trip(session):
    s = session
    s.post(it.SavePreset())
    s.wait_idle()
    name, data = s.client.downloads[-1]
    assert name == "Paper-Section-VI.json" and data.decode() == s.preset_json()
    s.post(it.SetTopology("Star"))
    s.wait_idle()
    assert data.decode() != s.preset_json()
    s.post(it.Upload(name, data))
    s.wait_idle()
    assert data.decode() == s.preset_json()


def test_session_downloads_the_run_as_csv(session):
    # guards the DownloadCsv intent: the run so far in the command line's trajectory.csv format
    import csv
    import io

    from app.outputs.files import CSV_HEADER
    s = session
    s.post(it.DownloadCsv())
    s.wait_idle()
    assert not s.client.downloads and s.client.notes[-1][0] == "Nothing to download yet"
    for _ in range(7):
        s.post(it.Step())
    s.wait_idle()
    s.post(it.DownloadCsv())
    s.wait_idle()
    name, data = s.client.downloads[-1]
    assert name == "Paper-Section-VI-run.csv"
    rows = list(csv.reader(io.StringIO(data.decode())))
    assert ",".join(rows[0]) == CSV_HEADER
    M = len(s.preset.followers)
    assert len(rows) == 1 + 8 * (M + 1)                       # t = 0 .. 0.7 s, leader + followers
    last = {r[1]: r for r in rows[-(M + 1):]}
    assert abs(float(last["L"][0]) - 0.7) < 1e-9
    for i in range(M):                                        # the session's own state, to print precision
        np.testing.assert_allclose([float(x) for x in last[f"R{i + 1}"][2:5]], s.sim.poses[i], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose([float(x) for x in last["L"][2:5]], s.sim.leader, rtol=1e-9, atol=1e-12)


def test_session_diverging_run_stops_with_message(session):
    s = session
    s.post(it.SetParam("coordination.scheme", "hold"))   # R = 10: diverges
    s.post(it.SetSpeed("max"))
    s.post(it.Play())
    _wait(lambda: not s.playing and s.sim_k > 0, timeout=120)
    assert s.sim.stopped or "diverge" in s.message
    assert any("diverged" in t for t, _ in s.client.notes)
    # still usable
    s.post(it.Reset())
    s.post(it.Step())
    s.wait_idle()
    assert s.sim_k == 1 and not s.errors


def test_prediction_generation_drops_stale(session):
    s = session
    _wait(lambda: s.pred_gen_drawn == s.pred_gen_requested > 0, timeout=60)
    g = s.pred_gen_drawn
    for r in ("100", "200", "300"):
        s.post(it.SetParam("mpc.R", r))
    s.wait_idle()
    _wait(lambda: s.pred_gen_drawn == s.pred_gen_requested, timeout=60)
    assert s.pred_result.scenario.R == 300
    assert s.pred_gen_drawn >= g + 3


def test_close_stops_threads(session):
    s = session
    s.close()
    s.worker.join(5)
    s.predictor.thread.join(5)
    assert not s.worker.is_alive() and not s.predictor.thread.is_alive()


def test_serve_prints_url_and_warns_for_network(capsys):
    from app.gui import serve
    d = serve(port=0, block=False)
    try:
        out = capsys.readouterr().out
        assert f"http://127.0.0.1:{d.port}/" in out and "WARNING" not in out
        assert d.sessions == {}
    finally:
        d.stop()
    d = serve(host="0.0.0.0", port=0, block=False)
    try:
        assert "open to the network" in capsys.readouterr().out
    finally:
        d.stop()


def test_typed_values_are_debounced(session):
    s = session
    for v in ("1", "10", "100"):          # keystrokes of "100" in the R box
        s.post(it.SetParam("mpc.R", v, typed=True))
    time.sleep(0.1)
    assert s.preset.mpc.R == 10             # not yet: the user is still typing
    _wait(lambda: s.preset.mpc.R == 100, timeout=10)
    s.post(it.SetParam("mpc.T", 0.0, typed=True))     # an intermediate invalid value...
    s.post(it.SetParam("mpc.T", 0.05, typed=True))    # ...is never applied nor refused
    s.post(it.Step())                                  # any other intent applies pending values first
    s.wait_idle()
    assert s.preset.mpc.T == 0.05 and s.sim_k == 1
    assert not any(t == "Refused: T" for t, _ in s.client.notes)


def test_every_bundled_preset_loads(session):
    s = session
    for label, path in gd.bundled_presets():
        s.post(it.LoadBundled(label))
        s.wait_idle()
        assert gd.json_equal(s.preset, core.read_preset(path)), label
        M = len(s.preset.followers)
        assert len(s.views.scene.robots) == M and len(s.views.panels.graph.rows) == (M if M <= MATRIX_MAX else 1)
        s.post(it.Step())
        s.wait_idle()
        assert s.sim_k == 1, label
    s.post(it.LoadBundled("../../etc/passwd"))
    s.wait_idle()
    assert any(t == "Refused: bundled preset" for t, _ in s.client.notes)
    assert not s.errors, s.errors


def test_single_edge_editor(session):
    s = session
    assert gd.adjacency(s.preset)[4, 3] == 0
    g = s.views.panels.graph

    def pair(src, dst):                        # what the one-edge editor posts for From -> To
        g.edge_from.value, g.edge_to.value = src, dst
        s.post(g.pair_intent())
    pair("R4", "R5")
    s.wait_idle()
    assert gd.adjacency(s.preset)[4, 3] == 1
    pair("Leader", "R3")
    s.wait_idle()
    assert s.preset.graph.B[2] == 1
    pair("R3", "R3")                           # self-loop: refused, unchanged
    s.post(it.ToggleEdge(receiver=8, sender=0))   # no R9: refused, unchanged
    s.wait_idle()
    assert any(t == "Refused: Edge R1 → R9" for t, _ in s.client.notes)
    assert any(t.startswith("Refused: Edge R3") for t, _ in s.client.notes)
    assert not s.errors


def test_large_formation_graph_editor_shows_lists_and_one_row(session):
    # guards GraphPanel.rebuild beyond MATRIX_MAX followers: M rows of M toggles (3600 buttons at
    # the browser's 60) are replaced by every receiver's in-neighbour list and one editable row
    s = session
    g = s.views.panels.graph
    s.post(it.LoadBundled(next(label for label, path in gd.bundled_presets() if path.name == "large-16.json")))
    s.wait_idle()
    M = len(s.preset.followers)
    assert M == 16 > MATRIX_MAX and len(g.rows) == 1
    listing = g.listing.content.replace("\u00a0", " ")
    assert "R1 ← (none)" in listing and "R2 ← R1" in listing and "R16 ← R8" in listing   # the binary tree
    assert g.rows[0].label == "R1 ←"
    s.post(it.ChooseAdjRow(4))
    s.wait_idle()
    assert g.rows_shown == [4] and g.rows[0].label == "R5 ←"
    assert tuple(g.rows[0].options) == row_labels(4, gd.adjacency(s.preset))
    s.post(g.toggle_intent(0, "○9"))                 # what clicking button 9 of that row posts
    s.wait_idle()
    A = gd.adjacency(s.preset)
    assert A[4, 8] == 1 and "R5 ← R2, R9" in g.listing.content.replace("\u00a0", " ")
    assert g.rows[0].options[8] == "●9"
    assert g.toggle_intent(0, "·5") is None          # its own button: nothing to post
    s.post(it.ChooseAdjRow(98))                      # unknown: ignored
    s.wait_idle()
    assert g.rows_shown == [4] and not s.errors, s.errors
    # back to a small formation: the whole matrix again
    s.post(it.LoadBundled(next(label for label, path in gd.bundled_presets() if path.name == "paper-section-vi.json")))
    s.wait_idle()
    assert len(g.rows) == 5 and g.listing is None and g.rows_shown == [0, 1, 2, 3, 4]



# ---------------------------------------------------------------------------------- the parts

def test_parameter_editors_come_from_the_schema(session):
    # guards parameters.hint / ParamsPanel: kind, choices, bounds and descriptions from core.fields
    from app.gui.parameters import PARAMS, hint
    from core.fields import field_spec
    from core.simulate import RESET_FIELDS
    w = session.views.panels.params.widgets
    assert set(w) == {q.path for q in PARAMS}
    for q in PARAMS:
        spec = field_spec(q.path)
        h = hint(spec)
        if spec.description:
            assert spec.description[1:] in h, (q.path, h)
        if spec.bounds_text():
            assert spec.bounds_text() in h, (q.path, h)
        assert ("resets the run" in h) == (q.path in RESET_FIELDS), q.path
        if spec.kind == "choice":
            assert tuple(w[q.path].options) == spec.choices, q.path
    assert hint(field_spec("mpc.N")) == "Prediction horizon, steps; 1 <= N <= 50; changing it resets the run"


def test_edit_for_maps_intents_to_edits(paper_preset):
    from app.gui.editing import edit_for
    assert edit_for(it.Play(), 0) is None
    assert edit_for(it.EditSlot((0.1, 0.2)), -1) is None             # the leader has no slot
    e = edit_for(it.EditSlot((0.1, 0.2)), 2)
    assert e.title == "Slot offset" and tuple(e.apply(paper_preset).followers[2].offset) == (0.1, 0.2)
    e = edit_for(it.EditHeading(90.0), -1)
    assert abs(e.apply(paper_preset).leader.pose[2] - np.pi / 2) < 1e-12
    e = edit_for(it.SetParam("mpc.Q", "1e3"), 0)
    assert e.title == "Q" and e.apply(paper_preset).mpc.Q == 1000.0
    e = edit_for(it.SetParam("limits.v_min", " "), 0)               # empty: back to -v_max
    assert e.apply(gd.set_field(paper_preset, "limits.v_min", -1.0)).limits.v_min is None
    with pytest.raises(PresetError, match=r"mpc.N: '2.5' is not a whole number"):
        edit_for(it.SetParam("mpc.N", "2.5"), 0).apply(paper_preset)
    assert edit_for(it.ToggleEdge(receiver=1, sender=0), 0).title == "Edge R1 → R2"


def test_plots_show_the_engine_record(session):
    # what the user sees in the e1 and v plots is the engine's own record (no second history)
    s = session
    for _ in range(6):
        s.post(it.Step())
    s.wait_idle()
    plots = s.views.panels.plots.plots
    _wait(lambda: len(plots["e1"].data[0]) == 7, 5)
    e1 = s.sim.history("e1")
    data = plots["e1"].data
    np.testing.assert_allclose(data[0], s.sim.history("t"))
    f = 1.0 if "(rad)" in plots["e1"].title else (1e3 if "(mrad)" in plots["e1"].title else 1e6)
    for i in range(e1.shape[1]):
        np.testing.assert_allclose(data[1 + i], e1[:, i] * f)
    _wait(lambda: len(plots["rounds"].data[0]) == 7, 5)            # the last plot of the same update
    v = plots["v"].data
    V = np.array(v[1:6]).T                                     # (samples, followers)
    np.testing.assert_allclose(V[1:], s.sim.history("v"))      # the inputs applied up to each time
    assert np.all(V[0] == 0)                                   # none before the first step
    # the limits (+-10 m/s) are far beyond the signal (|v| < 3.3 m/s): not drawn, named in the title
    assert np.isnan(v[6]).all() and np.isnan(v[7]).all()
    assert plots["v"].title == "v (m/s) with limits; limits 10 / -10 m/s off scale"
    s.post(it.SetParam("limits.v_max", 2.0))                   # now the bound binds: drawn
    for _ in range(3):
        s.post(it.Step())
    s.wait_idle()
    _wait(lambda: not np.isnan(plots["v"].data[6]).any(), 5)
    np.testing.assert_allclose(plots["v"].data[6], 2.0)
    assert plots["v"].title == "v (m/s) with limits; limits -10 m/s off scale"      # v_min = -10 stays


def test_live_stop_uses_the_engine_rule(session):
    # the designer stops a run by core.metrics.divergence on its own record, with the rule's reason
    from core import metrics
    s = session
    s.post(it.SetParam("coordination.scheme", "hold"))
    s.post(it.SetSpeed("max"))
    s.post(it.Play())
    _wait(lambda: not s.playing and s.sim_k > 0, timeout=120)
    s.wait_idle()
    res = s.sim.result()
    why = metrics.divergence(res.t, metrics.consensus_error(res), s.scenario.e_max)
    assert why is not None and why in s.message, (why, s.message)
    assert s.status == "stopped: diverging" and s.live.divergence() == why


def test_prediction_failure_is_reported_by_the_worker(session, monkeypatch):
    import core as core_mod
    s = session

    def boom(*a, **k):
        raise RuntimeError("no prediction today")
    monkeypatch.setattr(core_mod, "simulate", boom)
    s.post(it.SetParam("mpc.R", "123"))
    _wait(lambda: any("no prediction today" in e for e in s.errors), 30)
    # the predictor thread logs the error; the worker says so when it takes the failure (a moment later)
    _wait(lambda: s.notifications and s.notifications[-1][0] == "Internal error", 30)
    s.post(it.Step())
    assert s.wait_idle() and s.sim_k == 1                # the session goes on


def test_camera_fit_frames_the_run(paper_preset):
    from app.gui import camera
    p = paper_preset
    L = np.array(p.leader.pose[:2])
    fit = camera.fit(p, "run", L, np.zeros((5, 2)), None, 0.1, (1280.0, 800.0))
    pts = np.vstack([camera.leader_path(p), [f.pose[:2] for f in p.followers]])
    half_h = fit.height * np.tan(fit.fov / 2)                # half the visible height at the ground, m
    assert np.all(np.abs(pts[:, 1] - fit.look_at[1]) <= half_h)
    assert fit.grid is not None and fit.grid.width >= np.ptp(pts, axis=0).max()
    close = camera.fit(p, "formation", L, L + np.array([f.offset for f in p.followers]), None, 0.1)
    assert close.height < fit.height and close.grid is None


# ---------------------------------------------------------------------------------- a lecture's bugs (issue 9)

def _diverge(s):
    s.post(it.SetParam("coordination.scheme", "hold"))   # R = 10: diverges
    s.post(it.SetSpeed("max"))
    s.post(it.Play())
    _wait(lambda: not s.playing and s.sim_k > 0, timeout=120)
    s.wait_idle()


def test_a_diverging_run_can_be_watched(session):
    s = session
    _diverge(s)
    k = s.sim_k
    assert s.status == "stopped: diverging" and "diverges" in s.message
    assert "Press Play to watch it diverge" in s.notifications[-1][1]
    n = len(s.notifications)
    s.post(it.Play())                          # watch it: the run goes on, no new toast at every step
    s.wait_idle()
    _wait(lambda: s.sim_k > k + 30 or not s.playing, 60)
    assert s.sim_k > k + 30 and s.status in ("running (diverging)", "finished", "stopped (diverged)"), s.status
    assert not any(t == "The run diverged" for t, _ in s.notifications[n:])
    s.post(it.Reset())
    s.wait_idle()
    assert s.status == "ready" and not s.diverging and not s.message


def test_raising_R_clears_the_divergence_message(session):
    s = session
    _diverge(s)
    assert "diverges" in s.message
    s.post(it.SetParam("mpc.R", "1000"))           # now it converges: what was said no longer holds
    s.wait_idle()
    assert s.message == "" and s.status == "paused"
    s.post(it.Play())
    s.wait_idle()
    _wait(lambda: s.sim_t > 5 or not s.playing, 60)
    assert s.playing or s.sim.done, s.message


def test_dragging_a_slot_selects_that_robot(session):
    s = session
    assert s.view.selected == 0
    s.post(it.SlotDrag(3, "start", tuple(s.preset.followers[3].offset), time.perf_counter()))
    s.wait_idle()
    d = s.views.panels.design
    assert s.view.selected == 3 and d.robot.value == "R4"
    assert tuple(d.slot.value) == tuple(round(x, 4) for x in s.preset.followers[3].offset)
    s.post(it.SlotDrag(3, "end", (0.3, -0.2), time.perf_counter()))
    s.wait_idle()
    assert tuple(d.slot.value) == (0.3, -0.2)
    s.post(it.StartDrag(None, "start", tuple(s.preset.leader.pose[:2]), time.perf_counter()))
    s.wait_idle()
    assert s.view.selected == -1 and d.robot.value == "Leader"


# ---------------------------------------------------------------------------------- a lecture's tools (issue 9)

def test_undo_and_redo_every_edit(session):
    s = session
    p0 = s.preset_json()
    s.post(it.SetParam("mpc.R", "500"))
    s.post(it.SlotDrag(1, "start", tuple(s.preset.followers[1].offset), time.perf_counter()))
    for x in (0.1, 0.2, 0.3):                                      # one drag, three updates: one undo step
        s.post(it.SlotDrag(1, "update", (x, -x), time.perf_counter()))
    s.post(it.SlotDrag(1, "end", (0.35, -0.35), time.perf_counter()))
    s.wait_idle()
    p2 = s.preset_json()
    assert s.undo.counts == (2, 0) and tuple(s.preset.followers[1].offset) == (0.35, -0.35)
    s.post(it.Undo())
    s.wait_idle()
    assert s.preset.mpc.R == 500 and tuple(s.preset.followers[1].offset) != (0.35, -0.35)
    assert np.allclose(s.sim.scenario.offsets[1], s.preset.followers[1].offset)        # the run took it
    s.post(it.Undo())
    s.wait_idle()
    assert s.preset_json() == p0 and s.undo.counts == (0, 2)
    s.post(it.Undo())
    s.wait_idle()
    assert s.notifications[-1][0] == "Nothing to undo" and s.preset_json() == p0
    s.post(it.Redo())
    s.post(it.Redo())
    s.wait_idle()
    assert s.preset_json() == p2
    s.post(it.AddFollower())                                       # a new edit forgets what was undone
    s.post(it.Undo())
    s.wait_idle()
    assert s.preset_json() == p2 and len(s.views.scene.robots) == 5 and s.undo.counts == (2, 1)
    assert "Undo: 2 · redo: 1" in s.views.panels.design.legend.content


@pytest.mark.parametrize("kind", gd.TEMPLATES)
def test_pattern_templates(paper_preset, kind):
    q = gd.set_pattern(paper_preset, kind, 0.4)
    offs = np.array([f.offset for f in q.followers])
    pts = np.vstack([[0.0, 0.0], offs])                            # the leader and the slots
    d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
    assert d[np.triu_indices(len(pts), 1)].min() >= 0.4 - 1e-5     # nobody closer than the spacing
    assert [f.pose for f in q.followers] == [f.pose for f in paper_preset.followers]
    if kind == "Line":
        np.testing.assert_allclose(offs, [[0, -0.4 * k] for k in range(1, 6)], atol=1e-9)
    if kind == "Circle":
        np.testing.assert_allclose(np.hypot(*offs.T), max(0.4 / (2 * np.sin(np.pi / 5)), 0.4), atol=1e-6)
    with pytest.raises(PresetError, match="spacing"):
        gd.set_pattern(paper_preset, kind, 0.0)


def test_template_and_click_edges_in_the_session(session):
    s = session
    s.post(it.ApplyTemplate("Grid", 0.5))
    s.wait_idle()
    assert tuple(s.preset.followers[4].offset) == (0.0, -1.0) and s.undo.counts[0] == 1
    s.post(it.ApplyTemplate("Star", 0.5))                          # not a shape: refused, unchanged
    s.wait_idle()
    assert s.notifications[-1][0] == "Refused: Star pattern"
    assert gd.adjacency(s.preset)[4, 3] == 0
    s.post(it.ClickRobot(3))                                       # R4, then R5: R5 listens to R4
    s.wait_idle()
    assert s.view.edge_from == 3 and "Edge from **R4**" in s.views.panels.design.legend.content
    s.post(it.ClickRobot(4))
    s.wait_idle()
    assert gd.adjacency(s.preset)[4, 3] == 1 and s.view.edge_from == "none"
    s.post(it.ClickRobot(None))                                    # the leader, then R3: pins R3
    s.post(it.ClickRobot(2))
    s.wait_idle()
    assert s.preset.graph.B[2] == 1
    s.post(it.ClickRobot(2))                                       # the same robot twice: cancelled
    s.post(it.ClickRobot(2))
    s.wait_idle()
    assert s.preset.graph.B[2] == 1 and s.view.edge_from == "none" and not s.errors


def test_presentation_mode_and_log_scale(session):
    s = session
    size0, label0 = s.views.scene.size, s.views.scene.robots[0].label.font_screen_scale
    s.post(it.SetPresentation(True))
    s.wait_idle()
    assert s.views.presentation_css.visible and s.view.follow
    assert s.views.scene.size > 1.3 * size0 and s.views.scene.robots[0].label.font_screen_scale > label0
    assert s.views.scene.trails.head.thickness > 3.5
    s.post(it.SetPresentation(False))
    s.wait_idle()
    assert not s.views.presentation_css.visible and abs(s.views.scene.size - size0) < 1e-12
    s.post(it.SetLogScale(True))
    for _ in range(3):
        s.post(it.Step())
    s.wait_idle()
    plots = s.views.panels.plots.plots
    _wait(lambda: "log scale" in plots["e1"].title and len(plots["e1"].data[0]) == 4, 5)
    # |e1| >= the floor (the last series is the shown-time line, on a linear scale of its own)
    assert min(float(np.min(y)) for y in plots["e1"].data[1:-1]) > 0
    assert "log scale" not in plots["v"].title
    s.post(it.SetLogScale(False))
    s.wait_idle()
    _wait(lambda: "log scale" not in s.views.panels.plots.plots["e1"].title, 5)


def test_the_run_so_far_counts_the_qps_not_posed(session):
    # paper-hold (R = 10) meets unreachable input bounds from step 45 (docs/METHOD.md, 'When a bound cannot be met')
    s = session
    s.post(it.LoadBundled(next(lb for lb, p in gd.bundled_presets() if p.name == "paper-hold.json")))
    s.wait_idle()
    for _ in range(60):
        s.post(it.Step())
    s.wait_idle()
    dev, last = s.live.deviations()
    assert dev["steps_affected"] > 0 and dev["first_step"] is not None
    _wait(lambda: "steps deviated" in s.views.panels.analysis.run_so_far.content, 5)
    text = s.views.panels.analysis.run_so_far.content.replace("\\", "")     # as shown: markdown unescaped
    assert f"{dev['steps_affected']} steps deviated" in text and "input-bound rows widened" in text


def test_time_slider_shows_the_run_as_it_was(session):
    s = session
    for _ in range(20):
        s.post(it.Step())
    s.wait_idle()
    def r1():
        return s.views.scene.drawn_xy()[0]
    s.post(it.Scrub(0.5))
    s.wait_idle()
    _wait(lambda: np.allclose(r1(), s.sim.history("poses")[5, 0, :2], atol=1e-3 * s.views.scene.size), 5)  # at 0.5 s
    _wait(lambda: "Showing t = 0.5 s" in s.views.panels.run.status.content.replace("\\", ""), 5)
    assert s.views.panels.run.time.value == 0.5 and s.sim_k == 20          # the run itself did not move
    s.post(it.Scrub(2.0))                                                  # the end of the record: now
    s.wait_idle()
    assert s.view.scrub_t is None
    _wait(lambda: np.allclose(r1(), s.sim.poses[0, :2], atol=0.03 * s.views.scene.size), 5)


def test_ghost_compares_two_designs(session):
    s = session
    _wait(lambda: s.pred_result is not None, 60)
    s.post(it.KeepGhost())
    s.wait_idle()
    kept = s.ghost
    assert kept is s.pred_result and s.views.scene.ghost.visible
    s.post(it.SetParam("coordination.scheme", "hold"))
    s.post(it.SetParam("mpc.R", "1000"))
    s.post(it.Step())
    s.wait_idle()
    plots = s.views.panels.plots.plots
    # the compared plot's series: t, the live run, this design's prediction, the ghost, the shown time
    _wait(lambda: len(plots["largest"].data[0]) == 2 and np.isfinite(plots["largest"].data[3]).all(), 5)
    from core import metrics
    g = metrics.consensus_error(kept)
    np.testing.assert_allclose(plots["largest"].data[3], g[:2])            # the kept run's trace, same times
    s.post(it.ClearGhost())
    s.wait_idle()
    assert s.ghost is None and not s.views.scene.ghost.visible


def test_stability_curve_and_scale_bar(session):
    s = session
    s.post(it.LoadBundled(next(lb for lb, p in gd.bundled_presets() if p.name == "paper-hold.json")))
    s.wait_idle()
    note = s.views.panels.analysis.stability_note
    _wait(lambda: "R ≈" in note.content and "hold" in note.content, 60)     # the hold design's curve
    text = note.content.replace("\\", "")
    import re
    (cross,) = [float(x) for x in re.findall(r"R ≈ ([0-9.]+)", text)]
    assert 130 < cross < 140, text                                     # NOTES: stable for R > 134
    assert "N_u = 2: 1.65 (this design)" in text, text                 # the paper's N_u = 2, R = 10
    data = s.views.panels.analysis.stability.data
    assert all(np.isfinite(np.asarray(c)).all() for c in data)        # uPlot 1.6 draws nothing with a NaN
    k = int(np.argmax(data[3]))                                         # this design's line: R = 10
    assert abs(data[0][k] - 10) < 1e-9 and abs(data[1][k] - 1.651) < 0.005     # on the curve, exactly
    bar = s.views.scene.scale_bar.points
    assert s.views.scene.scale_label.text == "0.5 m" and abs(bar[0, 1, 0] - bar[0, 0, 0] - 0.5) < 1e-6


def test_edge_arrows_are_coloured_by_sender():
    from app.gui import look
    M = 14                                                      # beyond the 12 colours of the palette
    A = np.zeros((M, M))
    A[1, 0] = A[0, 1] = A[13, 12] = 1
    B = np.zeros(M)
    B[5] = 1
    xy = np.c_[np.arange(M, dtype=float), np.zeros(M)]
    pts, cols = look.edge_arrows(A, B, xy, np.array([0.0, 5.0]), 0.1)
    assert pts.shape == (4, 2, 3) and cols.dtype == np.uint8
    assert [tuple(c) for c in cols] == [look.color(1), look.color(0), look.color(12), look.LEADER_COLOR]
    assert pts[0, 0, 1] != 0 and pts[2, 0, 1] == 0              # a two-way edge is moved aside, a one-way not
