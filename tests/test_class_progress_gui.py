"""A tab's lesson progress kept for the class, without a browser (issue 26 item 4): a session whose student
is known writes its place in the lesson after each step, a new session of the same student (a reload, a
restarted server) resumes at that step with the earlier steps' reference solutions applied, an uploaded
lesson is counted but not resumed; and the Class view's table and CSV downloads."""
from __future__ import annotations

import csv
import io
import types

import pytest
from test_gui_lesson import _until, graph_intents
from test_gui_session import FakeClient

import core
from app.gui import design_edits as gd
from app.gui import intents as it
from app.gui.text import md_escape
from app.lessons.progress_store import ProgressStore
from app.lessons.reading import read_lesson


@pytest.fixture()
def server():
    import viser
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


@pytest.fixture()
def store(tmp_path):
    return ProgressStore(tmp_path / "class.sqlite")


@pytest.fixture()
def open_session(server, store):
    from app.gui import Session
    made = []

    def make(progress=store):
        s = Session(types.SimpleNamespace(server=server, progress=progress), FakeClient(server),
                    core.read_preset(gd.DEFAULT_PRESET))
        made.append(s)
        return s
    yield make
    for s in made:
        s.close()


def test_steps_are_kept_and_a_new_session_of_the_student_resumes_there(open_session, store):
    lesson = read_lesson("lemma-1")
    s = open_session()
    s.post(it.StudentKnown("sid-1", "Ada"))
    s.post(it.ChooseLesson("lemma-1"))
    _until(s, lambda: s.lesson.progress is not None, what="the lesson")
    assert [(r.student, r.name, r.lesson, r.title, r.step, r.steps) for r in store.rows()] == [
        ("sid-1", "Ada", "lemma-1", lesson.title, 0, 2)]
    for i in graph_intents(lesson.steps[0]):
        s.post(i)
    _until(s, lambda: s.lesson.progress.step == 1, what="step 1 passed")
    _until(s, lambda: store.latest("sid-1") is not None and store.latest("sid-1").step == 1, what="step 1 kept")
    s.post(it.SetStudentName("Ada L."))
    _until(s, lambda: store.latest("sid-1").name == "Ada L.", what="the new name kept")
    s.close()

    t = open_session()                          # the page reloaded: the same student, a new session
    assert t.lesson.progress is None
    t.post(it.StudentKnown("sid-1", "Ada L."))
    _until(t, lambda: t.lesson.progress is not None, what="the lesson resumed")
    tab = t.views.panels.lesson
    assert t.lesson.progress.step == 1 and t.lesson.progress.passed == [0]
    assert "Step 2 of 2" in tab.step.content and tab.name.value == "Ada L."
    assert not core.graph.has_spanning_tree(t.scenario.A, t.scenario.B)     # step 1's solution is applied
    assert ("Lesson resumed", f"{lesson.title}: step 1 passed before.") in t.notifications
    assert store.latest("sid-1").step == 1 and len(store.rows()) == 1
    assert not s.errors and not t.errors


def test_a_student_with_nothing_kept_starts_fresh_and_a_lesson_chosen_first_is_recorded(open_session, store):
    s = open_session()
    s.post(it.ChooseLesson("schemes"))           # chosen before the browser said who the student is
    _until(s, lambda: s.lesson.progress is not None, what="the lesson")
    assert store.rows() == []
    s.post(it.StudentKnown("sid-2", ""))
    _until(s, lambda: store.latest("sid-2") is not None, what="the lesson recorded once the student is known")
    assert store.latest("sid-2").lesson == "schemes" and s.lesson.progress.step == 0
    u = open_session()
    u.post(it.StudentKnown("sid-new", ""))
    u.post(it.Sync())
    _until(u, lambda: True)
    assert u.lesson.progress is None and "Choose a lesson" in u.views.panels.lesson.step.content


def test_an_uploaded_lesson_is_counted_but_not_resumed(open_session, store):
    s = open_session()
    s.post(it.StudentKnown("sid-3", ""))
    s.post(it.UploadLesson("mine.json", read_lesson("lemma-1").model_dump_json(exclude_none=True).encode()))
    _until(s, lambda: store.latest("sid-3") is not None, what="the uploaded lesson recorded")
    assert store.latest("sid-3").lesson == "upload:" + read_lesson("lemma-1").title
    t = open_session()
    t.post(it.StudentKnown("sid-3", ""))
    _until(t, lambda: t.student.id == "sid-3", what="the student known")
    assert t.lesson.progress is None


def test_without_a_progress_database_nothing_is_kept(open_session, tmp_path):
    s = open_session(progress=None)
    s.post(it.StudentKnown("sid-4", ""))
    s.post(it.ChooseLesson("lemma-1"))
    _until(s, lambda: s.lesson.progress is not None, what="the lesson")
    assert not list(tmp_path.iterdir()) and not s.errors


def test_the_class_view_table_and_its_downloads(server, store):
    from app.gui.class_view import ClassView
    for sid, step in (("a", 0), ("b", 1), ("c", 1), ("d", 2)):
        store.record(sid, sid.upper(), "lemma-1", "Lemma 1: <b>spanning</b>", step, 2)
    store.record("a", "A", "schemes", "Schemes", 0, 3)
    client = FakeClient(server, cid=7)
    view = ClassView(client, store)          # type: ignore[arg-type]
    try:
        text = view.table.content
        title = md_escape("Lemma 1: <b>spanning</b>")       # a title from a lesson file: no raw HTML
        assert f"**Holds most students back:** step 2 of *{title}* (2 of 4)." in text
        lemma = text.split("#### Lemma 1", 1)[1].split("####", 1)[0]
        assert "| 1 | 1 | |" in lemma and "| 2 | 2 | ← most held back here |" in lemma and "| finished | 1 | |" in lemma
        assert "<b>" not in text
        view.download_table()
        view.download_rows()
        (n1, table), (n2, rows) = client.downloads
        assert (n1, n2) == ("class-progress.csv", "class-students.csv")
        got = {(r["lesson"], r["step"]): int(r["students"]) for r in csv.DictReader(io.StringIO(table.decode()))}
        assert got == {("lemma-1", "1"): 1, ("lemma-1", "2"): 2, ("lemma-1", "finished"): 1, ("schemes", "1"): 1,
                       ("schemes", "2"): 0, ("schemes", "3"): 0, ("schemes", "finished"): 0}
        students = list(csv.DictReader(io.StringIO(rows.decode())))
        assert sorted((r["student"], r["lesson"], r["step"]) for r in students) == sorted(
            [("a", "lemma-1", "0"), ("b", "lemma-1", "1"), ("c", "lemma-1", "1"), ("d", "lemma-1", "2"),
             ("a", "schemes", "0")])
        store.record("a", "A", "lemma-1", "Lemma 1: <b>spanning</b>", 2, 2)     # a student moves on: re-read
        view.refresh()
        assert "| finished | 2 | |" in view.table.content.split("#### Lemma 1", 1)[1]
    finally:
        view.close()


def test_the_class_view_of_an_empty_class():
    from app.gui.class_view import table_md
    assert table_md([]) == "No student has started a lesson yet."


def test_a_lectures_fork_keeps_its_students_progress_and_the_lecture_port_serves_the_class_view(tmp_path):
    import asyncio

    from app.classroom import page_client as pc
    from app.gui import Designer
    from app.gui.student import KEY_ID
    from app.lessons.class_access import ClassSetup
    setup = ClassSetup(tmp_path / "class.sqlite")
    d = Designer(core.read_preset(gd.DEFAULT_PRESET), port=0, lecture=True, classroom=setup, prediction_workers=0)
    title = read_lesson("lemma-1").title

    async def main():
        s = pc.Student(f"ws://127.0.0.1:{d.lecture.forks.port}", 0)        # a student's fork of the lecture
        v = pc.Student(f"ws://127.0.0.1:{d.port}{setup.path}", 1)        # the lecturer's Class view
        try:
            await s.connect(120)
            await s.wait_for(lambda: KEY_ID in s.storage, 120, "the student's id kept in the page")
            await s.set_value("GuiDropdownMessage", "Lesson", title)
            await s.set_value("GuiButtonMessage", "Start lesson", True)
            await v.connect(120, panel=False)
            await v.wait_for(lambda: "| 1 | 1 |" in "\n".join(v.markdown.values()), 120, "one student on step 1")
            assert f"#### {md_escape(title)}" in "\n".join(v.markdown.values())
            assert not any("Class progress" in m for m in s.markdown.values())
        finally:
            await s.close()
            await v.close()
    try:
        asyncio.run(main())
        assert [(r.lesson, r.step) for r in ProgressStore(setup.db).rows()] == [("lemma-1", 0)]
    finally:
        d.stop()
