"""A student's progress in headless Chromium (issue 26 item 4): the student types a name, passes step 1 of
Lemma 1 with the mouse, reloads the page, and the Lesson tab resumes at step 2 with the name (the id kept
in the page's localStorage, the step in the class's SQLite file); the lecturer's Class view, opened at its
secret-token address in another browser context, draws the count and downloads the table as CSV."""
from __future__ import annotations

import csv
import io

import pytest
from browser_util import dismiss_webgl_toast, goto_tab, row, wait_for
from test_browser_lesson import drawn, toggle

from app.lessons.progress_store import ProgressStore
from app.lessons.reading import read_lesson

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


@pytest.fixture()
def class_designer(tmp_path):
    from app.gui import serve
    from app.lessons.class_access import ClassSetup
    d = serve(port=0, block=False, classroom=ClassSetup(tmp_path / "class.sqlite"))
    yield d
    d.stop()


def _session_after(d, before, what):
    new = wait_for(lambda: sorted(set(d.sessions) - before), 60, what=what)
    return d.sessions[new[-1]]


def test_progress_survives_a_reload_and_the_class_view_counts_it(browser, class_designer):
    d = class_designer
    db = ProgressStore(d.classroom.db)
    lesson = read_lesson("lemma-1")
    ctx = browser.new_context(viewport={"width": 1280, "height": 800}, accept_downloads=True)
    try:
        page = ctx.new_page()
        page.set_default_timeout(60_000)
        before = set(d.sessions)
        page.goto(f"http://127.0.0.1:{d.port}/")
        page.get_by_role("tab", name="Design").wait_for()
        s = _session_after(d, before, "the student's session")
        dismiss_webgl_toast(page)
        wait_for(lambda: s.student.id is not None, 60, what="the student's id from the page's localStorage")
        sid = s.student.id
        goto_tab(page, "Lesson")
        row(page, "Your name").locator("input").fill("Ada")
        wait_for(lambda: s.student.name == "Ada", 30, what="the typed name")
        row(page, "Lesson").locator("input").first.click()
        page.get_by_role("option", name=lesson.title, exact=True).click()
        page.get_by_role("button", name="Start lesson").click()
        drawn(page, "Step 1 of 2")
        toggle(page, s, 5, 2, "●")                    # step 1's reference solution: R5 stops hearing R2
        goto_tab(page, "Lesson")
        drawn(page, "✓ Step 1 passed.")
        wait_for(lambda: (r := db.latest(sid)) is not None and (r.step, r.name) == (1, "Ada"), 30,
                 what="step 2 reached, kept in the database")

        before = set(d.sessions)
        page.reload()
        page.get_by_role("tab", name="Design").wait_for()
        t = _session_after(d, before, "the reloaded page's session")
        dismiss_webgl_toast(page)
        wait_for(lambda: t.student.id == sid, 60, what="the same student after the reload")
        goto_tab(page, "Lesson")
        text = drawn(page, "Step 2 of 2")
        assert lesson.title in text
        assert row(page, "Your name").locator("input").input_value() == "Ada"

        view = browser.new_context(viewport={"width": 1280, "height": 800}, accept_downloads=True).new_page()
        try:
            view.goto(d.classroom.url(d.url))
            wait_for(lambda: "most held back here" in view.inner_text("body"), 60, what="the Class view's table")
            body = view.inner_text("body")
            assert "Class progress" in body and lesson.title in body and "Holds most students back: step 2 of" in body
            with view.expect_download() as got:
                view.get_by_role("button", name="Download the table (CSV)").click()
            table = list(csv.DictReader(io.StringIO(open(got.value.path(), encoding="utf-8").read())))
            assert {(r["step"], r["students"]) for r in table if r["lesson"] == "lemma-1"} == {
                ("1", "0"), ("2", "1"), ("finished", "0")}
        finally:
            view.context.close()
        assert "Class progress" not in page.inner_text("body")        # the student's page: none of it
    finally:
        ctx.close()
