"""The Lesson tab without a browser (issue 26): a session goes through the Lemma 1 lesson by posting the
design edits of its reference solution, as the Graph tab would; the check mark, the hints and the steps are
read from the tab's handles. Run checks take the predictor's whole run of the design (no second simulation).
"""
from __future__ import annotations

import json
import time

import pytest
from test_gui_session import open_session

import core
from app.gui import design_edits as gd
from app.gui import intents as it
from app.gui.text import md_escape
from app.lessons.reading import read_lesson


@pytest.fixture()
def session():
    with open_session(core.read_preset(gd.DEFAULT_PRESET)) as s:
        yield s


def _until(s, pred, timeout=120.0, what="condition"):
    """Wait until pred() holds once the worker is settled: a Sync is handled amid the worker's loop, before its
    lesson check (lessoning.follow) ends, so a second one is handled only after that check was drawn."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if s.wait_idle() and s.wait_idle() and pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def graph_intents(step) -> list[it.Intent]:
    """A step's reference solution as the Graph tab's toggles post them (edges [j, i], 1-based: i hears j)."""
    out: list[it.Intent] = []
    for e in step.solution:
        edge = e.add_edge or e.remove_edge
        assert edge is not None, "this test drives edge edits only"
        out.append(it.ToggleEdge(receiver=edge[1] - 1, sender=edge[0] - 1))
    return out


def test_lemma_1_lesson_through_the_session(session):
    s, tab = session, session.views.panels.lesson
    lesson = read_lesson("lemma-1")
    assert "Choose a lesson" in tab.step.content and tab.mark.content == ""
    s.post(it.ChooseLesson("lemma-1"))
    _until(s, lambda: s.lesson.progress is not None, what="the lesson")
    pr = s.lesson.progress
    assert pr.step == 0 and lesson.title in tab.about.content
    assert "Step 1 of 2" in tab.step.content and "Graph tab" in tab.step.content
    assert tab.mark.content.startswith("✗ **Not yet**") and "spanning" in tab.mark.content
    assert s.spanning_text().startswith("Spanning tree: **yes**")       # the start design, the paper's graph

    # hints open one at a time, then there is none left
    assert tab.hint.label == "Hint (2 left)" and not tab.hint.disabled and tab.hints.content == ""
    s.post(it.LessonHint())
    _until(s, lambda: "Hint 1." in tab.hints.content, what="hint 1")
    assert lesson.steps[0].hints[0].split()[0] in tab.hints.content and tab.hint.label == "Hint (1 left)"
    s.post(it.LessonHint())
    s.post(it.LessonHint())
    _until(s, lambda: "Hint 2." in tab.hints.content and ("No more hints", "Every hint of this step is open.")
           in s.notifications, what="hint 2 and no third")
    assert tab.hint.disabled

    # step 1: break the spanning tree (a design-only check: passed at once, before any run of the design)
    for i in graph_intents(lesson.steps[0]):
        s.post(i)
    _until(s, lambda: pr.step == 1, what="step 1 passed")
    assert not core.graph.has_spanning_tree(s.scenario.A, s.scenario.B)
    assert tab.notice.content.startswith("✓ **Step 1 passed.** Notice:") and "singular" in tab.notice.content
    assert "Step 2 of 2" in tab.step.content and tab.hints.content == "" and tab.hint.label == "Hint (2 left)"
    assert not tab.mark.content.startswith("✓")
    _until(s, lambda: tab.mark.content.startswith("✗"), what="step 2 checked on the broken design's predicted run")
    assert "spanning" in tab.mark.content

    # step 2: repair with one edge; the check reads 'converged' from the predictor's whole run of this design
    for i in graph_intents(lesson.steps[1]):
        s.post(i)
    _until(s, lambda: pr.finished, what="the lesson passed")
    assert core.graph.has_spanning_tree(s.scenario.A, s.scenario.B)
    assert json.loads(s.preset.to_json())["graph"] != json.loads(core.read_preset(gd.DEFAULT_PRESET).to_json())[
        "graph"]                                                           # R5 hears R3 now, not R2
    assert tab.mark.content.startswith("✓ **Lesson passed**: all 2 steps.")
    assert tab.notice.content.startswith("✓ **Step 2 passed.**")
    assert pr.passed == [0, 1]
    assert pr.evaluator.simulations == 0           # every run quantity came from the page's predicted run
    assert s.pred_result is not None and s.pred_result.scenario.preset.to_json() == s.preset.to_json()
    assert not s.errors


def test_undo_goes_back_a_design_not_a_step(session):
    """Undo works as usual inside a lesson: the design goes back; a passed step stays passed."""
    s, tab = session, session.views.panels.lesson
    lesson = read_lesson("lemma-1")
    s.post(it.ChooseLesson("lemma-1"))
    for i in graph_intents(lesson.steps[0]):
        s.post(i)
    _until(s, lambda: s.lesson.progress is not None and s.lesson.progress.step == 1, what="step 1 passed")
    s.post(it.Undo())
    _until(s, lambda: core.graph.has_spanning_tree(s.scenario.A, s.scenario.B), what="the undone edit")
    assert s.lesson.progress.step == 1 and "Step 2 of 2" in tab.step.content


def test_a_malformed_lesson_is_refused_naming_the_field(session):
    s = session
    before = s.preset_json()
    bad = json.loads(read_lesson("lemma-1").model_dump_json(exclude_none=True))
    bad["steps"][1]["check"]["all"][0]["quantity"] = "spaning_tree"
    s.post(it.UploadLesson("bad.json", json.dumps(bad).encode()))
    _until(s, lambda: any(t == "Refused: bad.json" for t, _ in s.notifications), what="the refusal")
    body = next(b for t, b in s.notifications if t == "Refused: bad.json")
    assert "steps[1].check.all[0].quantity: unknown quantity 'spaning_tree'" in body, body
    assert s.lesson.progress is None and s.preset_json() == before
    s.post(it.ChooseLesson("../presets/paper-section-vi"))                 # only the bundled lessons' names
    _until(s, lambda: ("Refused: lesson", "Unknown lesson.") in s.notifications, what="an unknown lesson refused")
    assert s.lesson.progress is None and s.preset_json() == before


def test_a_run_check_waits_for_the_predicted_run_and_never_simulates(session, monkeypatch):
    """With the predictor held back, step 2 (which reads 'converged') shows '…' and simulates nothing; the run
    handed over as the predictor would (PredictionReady) is what it then reads."""
    s, tab = session, session.views.panels.lesson
    lesson = read_lesson("lemma-1")
    asked: list = []

    def hold(sc, present=None):                     # the predictor takes the request and never answers
        asked.append(sc)
        return 1000 + len(asked)
    monkeypatch.setattr(s.predictor, "request", hold)
    s.post(it.ChooseLesson("lemma-1"))
    for i in graph_intents(lesson.steps[0]):
        s.post(i)
    _until(s, lambda: s.lesson.progress is not None and s.lesson.progress.step == 1, what="step 1 passed")
    time.sleep(1.0)
    assert s.wait_idle() and s.lesson.waiting and tab.mark.content.startswith("… **Checking**: waiting")
    assert s.lesson.progress.evaluator.simulations == 0
    res = core.simulate(asked[-1])                  # the broken design's whole run, as the predictor makes it
    assert asked[-1].preset.to_json() == s.preset_json()
    s.post(it.PredictionReady(s.pred_gen_requested, res))
    _until(s, lambda: tab.mark.content.startswith("✗ **Not yet**"), what="step 2 checked on the run handed over")
    assert not s.lesson.waiting and s.lesson.progress.step == 1 and s.lesson.progress.evaluator.simulations == 0
    assert "spanning" in tab.mark.content


def test_the_chooser_names_the_lesson_being_done(session):
    s, tab = session, session.views.panels.lesson
    title = read_lesson("horizons").title
    assert tab.chooser.value != title                 # the first bundled lesson by file name
    s.post(it.ChooseLesson("horizons"))
    _until(s, lambda: s.lesson.progress is not None, what="the lesson")
    assert tab.chooser.value == title and md_escape(title) in tab.about.content
