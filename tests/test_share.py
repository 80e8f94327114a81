"""Sharing a run: the HTML replay's recorded poses, the animation's frames, the figure formats and the
paper's figure set, and the `run` options that write them (the replay in a browser: test_browser_share.py)."""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import core
from app.outputs import animation, figures, paper_figures
from app.outputs import files as outputs

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "presets" / "paper-section-vi.json"


@pytest.fixture(scope="module")
def short_run():
    """The paper's case for 2 s (21 samples)."""
    return core.simulate(core.load_preset(PAPER).with_preset_changes(duration=2.0))


def cli(*args, timeout=300):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("FORMATION_DESIGNER_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "app.cli", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _csv_table(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, robot names, x y theta) parsed back from the trajectory.csv text (an independent reading)."""
    lines = outputs.trajectory_csv(result).splitlines()[1:]
    rows = [ln.split(",") for ln in lines]
    t = np.array([float(r[0]) for r in rows])
    names = np.array([r[1] for r in rows])
    xyz = np.array([[float(r[2]), float(r[3]), float(r[4])] for r in rows])
    return t, names, xyz


def _replayed_states(page: str) -> tuple[float, dict[float, dict[str, tuple[np.ndarray, np.ndarray]]]]:
    """Play the recording's messages in order: {time s: {"/robots/Ri" or "/leader": (world position, wxyz)}}
    after each time's messages. The bodies are one batched mesh under /slots (which sits at the leader): a
    body's world position is /slots' position plus its instance's position."""
    from app.gui import replay
    duration, msgs = replay.decode(page)
    root = np.zeros(3)
    pos = quat = None
    states: dict[float, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for n, (t, m) in enumerate(msgs):
        name = m.get("name", "")
        if name == "/slots" and m["type"] == "SetPositionMessage":
            root = np.asarray(m["position"], float)
        elif name == "/slots/bodies":
            props = m.get("props", m.get("updates", {}))
            if "batched_positions" in props:
                pos = np.asarray(props["batched_positions"], float).reshape(-1, 3)
            if "batched_wxyzs" in props:
                quat = np.asarray(props["batched_wxyzs"], float).reshape(-1, 4)
        if (n + 1 == len(msgs) or msgs[n + 1][0] != t) and pos is not None and quat is not None:
            M = len(pos) - 1
            names = [f"/robots/R{i + 1}" for i in range(M)] + ["/leader"]
            states[t] = {k: (root + pos[i], quat[i]) for i, k in enumerate(names)}
    return duration, states


# ---------------------------------------------------------------- the replay

def test_replayed_poses_match_trajectory_csv(paper_run):
    """Every sample of the paper's 30 s run, read back out of the page's embedded recording, is where
    trajectory.csv says each robot was (x, y to 1e-6 m, heading to 1e-6 rad), and the page is < 20 MB."""
    from app.gui import replay
    rep = replay.record(paper_run)
    assert len(rep.html.encode()) < 20e6
    assert len(rep.samples) == 301                       # T = 0.1 s: every sample, 10 per second
    duration, states = _replayed_states(rep.html)
    assert duration == pytest.approx(30.0, abs=1e-9)
    times = np.array(sorted(states))
    assert len(times) == 301
    t_csv, names, xyz = _csv_table(paper_run)
    M = paper_run.scenario.M
    checked = 0
    for k in range(len(paper_run.t)):
        tk = float(paper_run.t[k])
        tr = times[np.argmin(np.abs(times - tk))]
        assert abs(tr - tk) < 1e-9
        st = states[float(tr)]
        rows = np.flatnonzero(np.abs(t_csv - tk) < 1e-9)
        assert len(rows) == M + 1
        for r in rows:
            node = "/leader" if names[r] == "L" else f"/robots/{names[r]}"
            p, q = st[node]
            assert np.hypot(*(p[:2] - xyz[r, :2])) < 1e-6, (tk, node)
            yaw = 2 * math.atan2(q[3], q[0])
            assert abs(math.remainder(yaw - xyz[r, 2], 2 * math.pi)) < 1e-6, (tk, node)
            checked += 1
    assert checked == 301 * (M + 1)


def test_a_hundred_followers_replay_without_names_and_at_their_poses():
    from app.gui import replay
    res = core.simulate(core.load_preset(ROOT / "presets" / "swarm-tree-100.json").with_preset_changes(duration=0.3))
    page = replay.record(res).html
    _, states = _replayed_states(page)
    last = states[max(states)]
    assert max(np.hypot(*(last[f"/robots/R{i + 1}"][0][:2] - res.poses[-1, i, :2])) for i in range(100)) < 1e-6
    _, msgs = replay.decode(page)
    hidden = {m["name"] for _, m in msgs if m["type"] == "SetSceneNodeVisibilityMessage" and not m["visible"]}
    assert {f"/labels/R{i}" for i in range(1, 101)} <= hidden


def test_replay_page_names_the_preset_and_key_figures(short_run):
    from app.gui import replay
    rep = replay.record(short_run)
    assert "<title>Paper, Section VI - Formation Designer replay</title>" in rep.html
    assert 'id="fd-caption"' in rep.html and "final shape error" in rep.html
    # a trail piece per sample after the first, and the slots, the edges and the bodies are in the recording
    _, msgs = replay.decode(rep.html)
    names = {m.get("name") for _, m in msgs}
    assert sum(1 for n in names if n and n.startswith("/trail/")) == 20
    assert {"/slots/edges", "/slots/bodies", "/slots", "/labels/R1", "/slots/R5/ghost"} <= names


def test_replay_page_shows_a_preset_name_as_text(short_run):
    from app.gui import replay
    sc = short_run.scenario.with_preset_changes(name="<img src=x onerror=alert(1)>")
    res = core.simulate(sc, duration=0.2)
    page = replay.record(res).html
    assert "<img src=x" not in page and "&lt;img src=x onerror=alert(1)&gt;" in page


def test_replay_decimates_a_fine_run_to_ten_samples_per_second():
    from app.gui.replay import sample_indices
    t = np.arange(0, 301) * 0.02                    # T = 0.02 s
    idx = sample_indices(t)
    assert np.allclose(np.diff(t[idx][:-1]), 0.1)
    assert idx[-1] == 300


# ---------------------------------------------------------------- the animation

def test_gif_and_mp4_have_one_frame_per_tick_and_frames_differ(short_run, tmp_path):
    import imageio_ffmpeg
    from PIL import Image
    n_gif = animation.write_gif(tmp_path / "a.gif", short_run, fps=5, size=(320, 240))
    n_mp4 = animation.write_mp4(tmp_path / "a.mp4", short_run, fps=5, size=(320, 240))
    assert n_gif == n_mp4 == 11                      # 2 s at 5 frames per second, both ends
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 11 and im.size == (320, 240)
        gif = []
        for i in range(im.n_frames):
            im.seek(i)
            gif.append(np.asarray(im.convert("RGB"), np.int16))
            assert im.info["duration"] == 200
    assert all(np.abs(gif[i] - gif[i + 1]).max() > 0 for i in range(10))
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "a.mp4"))
    meta = next(reader)
    assert tuple(meta["size"]) == (320, 240) and meta["fps"] == pytest.approx(5)
    mp4 = [np.frombuffer(f, np.uint8).reshape(240, 320, 3).astype(np.int16) for f in reader]
    assert len(mp4) == 11
    assert np.abs(mp4[0] - mp4[-1]).mean() > 0.5
    assert not list(tmp_path.glob(".*"))             # no temporary file left


def test_a_dollar_in_the_name_is_not_math(short_run, tmp_path):
    sc = short_run.scenario.with_preset_changes(name=r"costs $\\foo$")
    res = core.simulate(sc, duration=0.2)
    assert animation.write_gif(tmp_path / "a.gif", res, fps=10, size=(160, 120)) == 3


def test_frame_times_pick_the_nearest_sample(short_run):
    times, idx = animation.frame_times(short_run, 4.0)
    assert len(times) == 9                           # 0, 0.25, ..., 2.0 s
    assert np.all(np.abs(short_run.t[idx] - times) <= 0.05 + 1e-12)


@pytest.mark.parametrize("text, why", [("320", "WIDTHxHEIGHT"), ("321x240", "even"), ("32x32", "64..3840"),
                                       ("ax2", "WIDTHxHEIGHT")])
def test_bad_sizes_are_refused_with_the_reason(text, why):
    with pytest.raises(ValueError, match=why):
        animation.parse_size(text)


# ---------------------------------------------------------------- figures

def test_default_figures_are_the_png_figures_of_before(short_run):
    figs = figures.all_figures(short_run)
    assert tuple(figs) == figures.FIGURE_NAMES
    assert figs["errors.png"] == figures.errors_png(short_run)
    assert all(b.startswith(b"\x89PNG") for b in figs.values())


def test_svg_and_pdf_figures(short_run):
    svg = figures.all_figures(short_run, "svg")
    pdf = figures.all_figures(short_run, "pdf")
    assert tuple(svg) == ("trajectories.svg", "velocities.svg", "angular_velocities.svg", "errors.svg")
    assert all(b"<svg" in b[:1000] for b in svg.values())
    assert all(b.startswith(b"%PDF") for b in pdf.values())
    assert figures.all_figures(short_run, "svg") == svg          # no date inside: the same run, the same bytes
    with pytest.raises(ValueError, match="jpg"):
        figures.all_figures(short_run, "jpg")


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 - 0.5 and b.x0 < a.x1 - 0.5 and a.y0 < b.y1 - 0.5 and b.y0 < a.y1 - 0.5


@pytest.mark.parametrize("which", [*paper_figures.PANELS, "combined"])
def test_paper_figures_fit_a_column_and_legends_stay_off_the_axes(paper_run, which):
    import matplotlib.pyplot as plt
    fig = paper_figures.combined(paper_run) if which == "combined" else paper_figures.figure(paper_run, which)
    try:
        w, _ = fig.get_size_inches()
        assert w == pytest.approx(paper_figures.PAGE_IN if which == "combined" else paper_figures.COLUMN_IN)
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        page = fig.bbox
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
        assert len(legends) == len(fig.axes)
        # each axes with what is drawn of its axis (tick labels, labels, title), without its legend
        taken = [ax.get_tightbbox(r, bbox_extra_artists=[]) for ax in fig.axes]
        for lg in legends:
            box = lg.get_window_extent(r)
            assert page.x0 - 0.5 <= box.x0 and box.x1 <= page.x1 + 0.5 and page.y0 - 0.5 <= box.y0, which
            assert not any(_overlaps(box, t) for t in taken), which
        labels = [ax.get_ylabel() for ax in fig.axes]
        math_labels = {"e1": "$e_1$ (rad)", "omega": r"$\omega$ (rad/s)", "v": "$v$ (m/s)",
                       "e2-z2": r"$e_2$, $z_2$ component (m)", "e2-z3": r"$e_2$, $z_3$ component (m)"}
        for key, lab in math_labels.items():
            if which in (key, "combined"):
                assert lab in labels
    finally:
        plt.close(fig)


def test_paper_figure_files(short_run):
    out = paper_figures.paper_figures(short_run, "pdf")
    assert list(out) == paper_figures.names("pdf")
    assert all(b.startswith(b"%PDF") for b in out.values())


# ---------------------------------------------------------------- the command line

def test_run_writes_the_shared_files(tmp_path):
    out = tmp_path / "o"
    p = cli("run", PAPER, "--out", out, "--duration", 1, "--html", "--gif", "--mp4", "--fps", 5, "--size",
            "160x120", "--format", "svg", "--paper-figures")
    assert p.returncode == 0, p.stderr
    names = {f.name for f in out.iterdir()}
    assert names == {"summary.json", "trajectory.csv", "trajectories.svg", "velocities.svg",
                     "angular_velocities.svg", "errors.svg", "replay.html", "animation.gif", "animation.mp4",
                     *paper_figures.names("svg")}
    assert "replay.html" in p.stdout and "animation.mp4" in p.stdout
    shared = p.stdout.split("Shared:\n")[1].splitlines()
    assert [ln.split(":")[0].strip() for ln in shared] == ["paper figures", "replay.html", "animation.gif",
                                                           "animation.mp4"]
    mb = float(shared[1].split(":")[1].split("MB")[0])
    assert mb == pytest.approx((out / "replay.html").stat().st_size / 1e6, abs=0.006)
    from PIL import Image
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 6 and im.size == (160, 120)
    assert "viser" not in p.stdout.split("\n")[0]      # no server banner in the summary
    # asked again without --force: refused, naming the replay, nothing touched
    before = {f.name: f.read_bytes() for f in out.iterdir()}
    p2 = cli("run", PAPER, "--out", out, "--duration", 1, "--html")
    assert p2.returncode == 2 and "replay.html" in p2.stderr
    assert {f.name: f.read_bytes() for f in out.iterdir()} == before


@pytest.mark.parametrize("args, where", [(("--size", "100x101"), "--size"), (("--fps", "0"), "--fps"),
                                         (("--fps", "abc"), "--fps"), (("--format", "jpg"), "--format"),
                                         (("--gif", "--fps", "60", "--duration", "400"), "--fps")])
def test_bad_share_options_exit_2_and_write_nothing(tmp_path, args, where):
    out = tmp_path / "o"
    p = cli("run", PAPER, "--out", out, *args)
    assert p.returncode == 2, p.stderr
    assert where in p.stderr and "Traceback" not in p.stderr
    assert not out.exists()


def test_key_figures_agree_with_the_summary(short_run):
    from app.gui.replay import key_figures
    from core.analysis import analyze
    from core.metrics import summarize
    s = summarize(short_run, analyze(short_run.scenario))
    kf = dict(key_figures(short_run))
    assert kf["followers"].startswith("5,")
    assert kf["final shape error"] == f"{s['final']['shape_error']:.3g} m"
    st = s["settling_time"]["1e-2"]
    assert kf["consensus error < 0.01"] == (f"from {st:.3g} s" if st is not None else "never (within the run)")
    assert kf["peak |v|, |ω|"].startswith(f"{s['max']['v']:.3g} m/s")
