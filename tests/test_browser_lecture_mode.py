"""Lecture mode (`serve --lecture`, issue 11) in real Chromium tabs: the tab that opened the lecturer URL runs
the shared design; a student's tab sees the same run, its clicks change nothing, and its Fork link opens a
designer of its own that starts from the lecturer's design."""
from __future__ import annotations

import pytest
from browser_util import VIEWPORT, dismiss_webgl_toast, row, wait_for

import core
from app.gui import design_edits as gd
from app.gui import intents as it


@pytest.fixture(scope="module")
def lecture():
    from app.gui.server import Designer
    d = Designer(core.read_preset(gd.DEFAULT_PRESET), port=0, lecture=True)
    yield d
    d.stop()


def _page(browser, url):
    page = browser.new_context(viewport=VIEWPORT).new_page()
    page.goto(url)
    page.get_by_text("Paper, Section VI").first.wait_for(timeout=60_000)
    dismiss_webgl_toast(page)
    return page


def test_lecturer_controls_students_watch_and_fork(browser, lecture):
    L = lecture.lecture
    assert L is not None
    s = L.session
    teacher = _page(browser, L.lecturer_url(lecture.url))
    student = _page(browser, lecture.url)
    wait_for(lambda: len(L.lecturers) == 1 and len(L.viewers) == 1, 30, what="one lecturer and one viewer")
    assert "You control the lecture" in teacher.locator("body").inner_text()
    student.get_by_text("You are watching the lecture").wait_for(timeout=20_000)

    # the student's page offers the same controls, made inert; a click that gets through anyway is refused
    play = row(student, "Run").get_by_role("button", name="Play", exact=True)
    play.dispatch_event("click")
    student.wait_for_timeout(1500)
    assert s.wait_idle() and not s.playing and s.sim_k == 0
    assert lecture.sessions == {}                     # a watching tab has no session of its own

    # the lecturer plays: both pages show the same run advancing
    row(teacher, "Run").get_by_role("button", name="Play", exact=True).click()
    wait_for(lambda: s.sim_t > 1.0, 60, what="the lecture's run to advance")

    def shown_t(page) -> float:
        text = page.locator("body").inner_text()
        return float(text.split("t = ", 1)[1].split(" s", 1)[0])
    wait_for(lambda: shown_t(student) > 1.0, 30, what="the student's page to show the run")

    # a lecturer's edit is the lecture's; the student's fork starts from it and is the student's own
    row(teacher, "Run").get_by_role("button", name="Pause", exact=True).click()
    s.post(it.SetParam("mpc.R", "55"))
    wait_for(lambda: s.wait_idle() and s.preset.mpc.R == 55.0, 30, what="the lecturer's edit")
    with student.context.expect_page(timeout=30_000) as popup:
        student.locator("#fd-fork").click()
    fork = popup.value
    fork.get_by_text("Paper, Section VI").first.wait_for(timeout=60_000)
    forks = L.forks
    wait_for(lambda: len(forks.sessions) == 1, 60, what="the fork's session")
    mine = next(iter(forks.sessions.values()))
    assert mine.preset.mpc.R == 55.0 and mine.preset.to_json() == s.preset.to_json()
    assert f":{forks.port}/" in fork.url
    dismiss_webgl_toast(fork)
    row(fork, "Run").get_by_role("button", name="Step", exact=True).click()
    wait_for(lambda: mine.wait_idle() and mine.sim_k == 1, 30, what="the fork to step")
    k = s.sim_k
    assert s.wait_idle() and s.sim_k == k and not s.playing    # the lecture did not move
    assert "You are watching" not in fork.locator("body").inner_text()
    fork.context.close()
    student.context.close()
    teacher.context.close()
    wait_for(lambda: not L.lecturers and not L.viewers, 30, what="the tabs to leave")
