"""A playing session draws the scene once per step of the run at most (issue 25: the session's cost). At 1x the
paper's run steps 10 times a second (T = 0.1 s) while the scene's rate is SCENE_HZ = 25: before, 15 frames a
second drew the same poses again, about a quarter of the session's CPU."""
from __future__ import annotations

import time

import pytest
from test_gui_session import open_session

import core
from app.gui import design_edits as gd
from app.gui import intents as it


@pytest.fixture()
def session():
    with open_session(core.read_preset(gd.DEFAULT_PRESET)) as s:
        yield s


def test_a_frame_per_step_at_most_while_playing(session, monkeypatch):
    from app.gui.session import SCENE_HZ
    s = session
    frames: list[int] = []
    draw = s.views.show_frame

    def counted(live, view, trails):
        frames.append(live.sim.k)
        return draw(live, view, trails)
    monkeypatch.setattr(s.views, "show_frame", counted)
    s.post(it.SetSpeed("1x"))
    s.post(it.Play())
    assert s.wait_idle()
    end = time.monotonic() + 120
    while s.sim_k < 2 and time.monotonic() < end:     # the first step compiles the kernels
        time.sleep(0.02)
    k0 = s.sim_k
    time.sleep(3.0)
    s.post(it.Pause())
    assert s.wait_idle()
    steps = s.sim_k - k0
    playing = [k for k in frames if k0 < k <= k0 + steps]
    print(f"\n{steps} steps, {len(playing)} frames while playing at 1x (SCENE_HZ {SCENE_HZ:g})")
    assert steps >= 10, "the run hardly played"
    repeats = sum(a == b for a, b in zip(playing, playing[1:], strict=False))
    assert repeats == 0, f"{repeats} frames drew a step already drawn"
    assert len(playing) >= steps / 2, "the scene no longer follows the run"
