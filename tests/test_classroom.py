"""Sessions driven without a browser (app.classroom's protocol clients) and `serve --processes K`.

What is asserted is behaviour, never timing (timeouts are generous): each client's clicks start and
pause its own run, an edit or a drag in one session reaches that session only, and with two processes
both serve sessions on the one port and Ctrl-C stops them all.
"""
from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
from pathlib import Path

import msgspec
import numpy as np
import pytest
import zstandard

from app.classroom import load as cr
from app.classroom import page_client as pc

ROOT = Path(__file__).resolve().parents[1]
WAIT = 180.0        # s: generous, the CI machine is loaded


# ------------------------------------------------------------------------------------------ pure parts

def _frame(messages, buffers=()):
    """A server frame as viser 1.1.1 writes it (viser/infra/_infra.py, _message_producer)."""
    inner = msgspec.msgpack.encode({"messages": messages, "timestampSec": 1.0,
                                    "binaryBufferLengths": [len(b) for b in buffers]})
    comp = zstandard.ZstdCompressor(level=1).compress(inner)
    head = len(inner).to_bytes(8, "little") + len(comp).to_bytes(8, "little") + comp
    pad = b"\0" * ((8 - len(head) % 8) % 8)
    return head + pad + b"".join(buffers)


def test_decode_frame_reads_messages_and_buffer_lengths():
    pts = np.zeros((10, 2, 3), np.float32).tobytes()
    msgs = [{"type": "GuiUpdateMessage", "uuid": "u1", "updates": {"_markdown": "**t = 3.4 s** / 90 s · running"}},
            {"type": "SceneNodeUpdateMessage", "name": "/prediction",
             "updates": {"points": {"__binary_index": 0, "dtype": "<f4"}}}]
    got, lengths = pc.decode_frame(_frame(msgs, [pts]))
    assert got == msgs and lengths == [240]


def test_student_reads_status_title_handles_and_predictions():
    s = pc.Student("ws://unused")
    s._apply({"type": "GuiMarkdownMessage", "uuid": "m1", "props": {"order": 1, "_markdown": "", "visible": True}},
             1.0, [])
    s._apply({"type": "GuiButtonGroupMessage", "uuid": "b1", "value": "Play",
              "props": {"label": "Run", "options": ["Play", "Pause"]}}, 1.0, [])
    s._apply({"type": "GuiUpdateMessage", "uuid": "m1",
              "updates": {"_markdown": "**t = 12.5 s** / 300 s · paused\n\nspanning tree"}}, 2.0, [])
    s._apply({"type": "GuiUpdateMessage", "uuid": "m2",
              "updates": {"_markdown": "### Mine\n5 followers · scheme *drop* · solver *gpnn*"}}, 2.0, [])
    assert s.status is not None and (s.status.t, s.status.state, s.status.at) == (12.5, "paused", 2.0)
    assert "scheme *drop*" in s.title and s.handle("GuiButtonGroupMessage", "Run")["uuid"] == "b1"
    upd = {"type": "SceneNodeUpdateMessage", "name": pc.PREDICTION_NODE,
           "updates": {"points": {"__binary_index": 0, "dtype": "<f4"}}}
    s._apply(upd, 3.0, [pc.EMPTY_LINE_BYTES])          # an emptied line is no prediction drawn
    assert s.predictions == 0
    s._apply(upd, 3.0, [10 * pc.EMPTY_LINE_BYTES])
    assert s.predictions == 1


def test_run_speed_counts_running_time_only():
    St = pc.Status
    lines = [St(10.0, "running", 0.0), St(11.0, "running", 1.0), St(12.0, "running", 2.0),
             St(12.1, "paused", 2.1), St(12.1, "running", 7.0),          # 5 s paused: left out
             St(12.6, "running", 8.0)]                                   # this second at half speed
    assert cr.run_speed(lines, 0.0, 10.0) == pytest.approx(2.5 / 3.0)
    assert cr.run_speed(lines, 0.0, 1.5) is None                         # under a second of running
    assert cr.percentile([3.0, 1.0, 2.0], 50) == 2.0 and cr.percentile([], 95) is None
    assert cr.percentile([0.0, 10.0], 95) == pytest.approx(9.5)


# ------------------------------------------------------------------------------------------ one process

@pytest.fixture(scope="module")
def long_designer(tmp_path_factory):
    from app.gui import serve
    d = serve(cr.classroom_preset(600.0, str(tmp_path_factory.mktemp("classroom"))), port=0, block=False)
    yield d
    d.stop()


async def _open(url, n):
    ss = []
    for i in range(n):
        s = pc.Student(url, i)
        await s.connect(WAIT)
        ss.append(s)
    return ss


def test_protocol_clients_each_drive_their_own_session(long_designer):
    # guards: one Session per websocket (Designer._on_connect) and its own design and run, seen through the
    # same messages a page gets and sends: the Run buttons, the Scheme dropdown, a slot gizmo
    d = long_designer
    url = f"ws://127.0.0.1:{d.port}"

    async def main():
        before = set(d.sessions)
        ss = await _open(url, 4)
        try:
            ids = sorted(set(d.sessions) - before)
            assert len(ids) == 4
            sessions = [d.sessions[i] for i in ids]         # client ids grow in the order of connection
            for s in ss:
                assert s.status.state == "ready" and "scheme *exchange*" in s.title
            # each Play starts its own run: the status each client is shown says so
            for s in ss[:3]:
                await s.click("Play")
            for s in ss[:3]:
                await s.wait_for(s.playing, WAIT, "running")
            assert [x.playing for x in sessions] == [True, True, True, False]
            assert ss[3].status.state == "ready"
            # a pause in one session leaves the others running, and their runs go on
            await ss[0].click("Pause")
            await ss[0].wait_for(lambda: ss[0].status.state == "paused", WAIT, "paused")
            t = [s.status.t for s in ss[1:3]]
            for s, t0 in zip(ss[1:3], t, strict=True):
                await s.wait_for(lambda s=s, t0=t0: s.status.t > t0 + 0.3, WAIT, "the run going on")
            assert sessions[1].playing and sessions[2].playing and not sessions[0].playing
            # an edit in session 1 reaches its title and design only
            n0 = ss[1].predictions
            await ss[1].set_value("GuiDropdownMessage", pc.SCHEME_LABEL, "drop")
            await ss[1].wait_for(lambda: "scheme *drop*" in ss[1].title, WAIT, "the new title")
            await ss[1].wait_for(lambda: ss[1].predictions > n0, WAIT, "the new predicted run")
            assert [x.preset.coordination.scheme for x in sessions] == ["exchange", "drop", "exchange", "exchange"]
            # a drag of R1's slot in session 2 moves that design's slot only
            slot = "/slots/R1"
            x0, y0 = ss[2].gizmos[slot][1][:2]
            offsets = [x.preset.followers[0].offset for x in sessions]
            await ss[2].drag(slot, [(x0 + 0.02 * j, y0) for j in range(1, 11)])
            await ss[2].wait_for(lambda: sessions[2].preset.followers[0].offset != offsets[2], WAIT, "the slot moved")
            for k in (0, 1, 3):
                assert sessions[k].preset.followers[0].offset == offsets[k]
            for s in ss:
                assert s.closed is None
            for x in sessions:
                assert not x.errors, x.errors
        finally:
            for s in ss:
                await s.close()
    asyncio.run(main())


# ------------------------------------------------------------------------------------------ K processes

def _children(pid):
    """The designer processes under pid (multiprocessing's spawned children, not its resource tracker)."""
    import psutil
    return [p for p in psutil.Process(pid).children(recursive=True) if any("spawn_main" in a for a in p.cmdline())]


def _serving(children, port):
    """pid -> the client ports of the websockets each designer process has open on port."""
    out = {}
    for p in children:
        conns = p.net_connections(kind="tcp")
        out[p.pid] = {c.raddr.port for c in conns if c.status == "ESTABLISHED" and c.laddr.port == port and c.raddr}
    return out


def test_two_processes_on_one_port_both_serve_sessions_and_ctrl_c_stops_all(tmp_path):
    # guards: app.gui.processes: K designer processes listening on one port (SO_REUSEPORT), sessions
    # independent, the URL printed once, Ctrl-C to the command stops every process
    preset = cr.classroom_preset(600.0, str(tmp_path))
    srv = cr.Server(preset, processes=2, timeout=WAIT)
    try:
        port = int(srv.url.rsplit(":", 1)[1].strip("/"))
        assert srv.url.startswith("http://127.0.0.1:")
        assert sum("Formation Designer: open" in ln for ln in srv.lines) == 1, srv.lines
        kids = _children(srv.proc.pid)
        assert len(kids) == 2

        async def main():
            ss: list[pc.Student] = []
            try:
                # connect until both processes hold a session (the kernel picks; 2^-29 to miss with 30)
                for i in range(30):
                    s = pc.Student(srv.ws_url, i)
                    await s.connect(WAIT)
                    ss.append(s)
                    by = _serving(kids, port)
                    if sum(bool(v) for v in by.values()) >= 2:
                        break
                by = _serving(kids, port)
                listening = [p for p in kids if by[p.pid]]
                assert len(listening) == 2, (by, [p.pid for p in kids])
                # one client of each process plays: its own run starts; the other clients stay ready
                owner = {s.index: pid for s in ss for pid, ports in by.items() if s.ws.local_address[1] in ports}
                first = {pid: next(s for s in ss if owner.get(s.index) == pid) for pid in by if by[pid]}
                for s in first.values():
                    await s.click("Play")
                for s in first.values():
                    await s.wait_for(s.playing, WAIT, "running")
                    t0 = s.status.t
                    await s.wait_for(lambda s=s, t0=t0: s.status.t > t0 + 0.3, WAIT, "the run going on")
                others = [s for s in ss if s not in first.values()]
                for s in others:
                    assert s.status.state == "ready", s.status
                # an edit in one process's session does not reach the other process's
                a, b = first.values()
                await a.set_value("GuiDropdownMessage", pc.SCHEME_LABEL, "drop")
                await a.wait_for(lambda: "scheme *drop*" in a.title, WAIT, "the new title")
                assert "scheme *exchange*" in b.title
            finally:
                for s in ss:
                    await s.close()
        asyncio.run(main())
        pids = [p.pid for p in kids]
    finally:
        rc = srv.stop(timeout=60)
    assert rc == 0, srv.lines[-20:]
    import psutil
    assert not [p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
    assert any("Stopping." in ln for ln in srv.lines), srv.lines[-10:]


def test_one_process_is_todays_server(tmp_path):
    # guards: serve --processes 1 is the single process of before: one listener, the process itself
    srv = cr.Server(cr.classroom_preset(60.0, str(tmp_path)), processes=1, timeout=WAIT)
    try:
        port = int(srv.url.rsplit(":", 1)[1].strip("/"))
        import psutil
        me = psutil.Process(srv.proc.pid)
        assert any(c.laddr.port == port and c.status == "LISTEN" for c in me.net_connections(kind="tcp"))
        # its children are the prediction workers (app.gui.predictor), none of them a designer on the port
        listeners = [p for p in me.children(recursive=True)
                     if any(c.laddr.port == port and c.status == "LISTEN" for c in p.net_connections(kind="tcp"))]
        assert not listeners
    finally:
        assert srv.stop(timeout=60) == 0


# ------------------------------------------------------------------------------------------ the bench

def test_bench_classroom_prints_the_table_with_targets(tmp_path):
    # guards: `formation-designer bench --classroom N` end to end (server subprocess, clients, table, JSON)
    out = tmp_path / "c.json"
    p = subprocess.run([sys.executable, "-m", "app.cli", "bench", "--classroom", "2", "--seconds", "6",
                        "--warm-up", "3", "--drag-every", "2", "--json", str(out)], cwd=ROOT, capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    for words in ("click -> status p95", "edit -> title p95", "edit -> new prediction p95", "<= 0.2", ">= 0.98",
                  "received per client [kB/s]", "server CPU per session"):
        assert words in p.stdout, p.stdout
    row = json.loads(out.read_text())["classroom"][0]
    assert row["sessions"] == 2 and row["processes"] == 1
    assert row["samples"]["click"] >= 2 and row["samples"]["title"] >= 1
    assert row["kB_s_per_client"] > 0 and row["messages_s_per_client"] > 0 and row["server_cores"] > 0


def test_bench_lecture_viewers_follow_the_lecturers_run(tmp_path):
    # guards: `bench --classroom N --lecture` end to end: serve --lecture, the lecturer's token read from its
    # output, the lecturer's run playing, every viewer receiving it (one shared drawing)
    out = tmp_path / "l.json"
    p = subprocess.run([sys.executable, "-m", "app.cli", "bench", "--classroom", "3", "--lecture", "--seconds", "6",
                        "--warm-up", "3", "--json", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    for words in ("Lecture (serve --lecture)", "server CPU [cores]", "msg/s per viewer", "< 0.5 core"):
        assert words in p.stdout, p.stdout
    row = json.loads(out.read_text())["lecture"][0]
    assert row["viewers"] == 3 and row["server_cores"] > 0
    assert row["messages_s_per_viewer"] > 5 and row["kB_s_per_viewer"] > 0      # the viewers see the run move
    assert row["viewer_lag_p95_s"] is not None and abs(row["viewer_lag_p95_s"]) < 2.0
    assert row["run_speed"] is not None and row["run_speed"] > 0.5


def test_bench_classroom_bad_arguments_exit_2():
    for args in (["--classroom", "0"], ["--classroom", "a,b"], ["--classroom", "2", "--seconds", "-1"]):
        p = subprocess.run([sys.executable, "-m", "app.cli", "bench", *args], cwd=ROOT, capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == 2, (args, p.stdout, p.stderr)
        assert "--classroom" in p.stderr or "--seconds" in p.stderr


def test_processes_stop_on_sigterm_too(tmp_path):
    # guards: `kill PID` of `serve --processes 2` ends the children as Ctrl-C does
    srv = cr.Server(cr.classroom_preset(60.0, str(tmp_path)), processes=2, timeout=WAIT)
    kids = [p.pid for p in _children(srv.proc.pid)]
    srv.proc.send_signal(signal.SIGTERM)
    srv.proc.wait(60)
    import psutil
    assert not [p for p in kids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
