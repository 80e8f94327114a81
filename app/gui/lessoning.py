"""The session's handlers of the Lesson tab (the worker calls them) and the lesson's hook on the design.

Choosing a lesson loads its start preset like a bundled preset (undoable) and starts a
``app.lessons.progress.LessonProgress``. After every design change (``follow``, once per design, not while a
gizmo is held) the current step is checked on the session's design: design quantities at once; a step that
reads run quantities waits for the predictor's whole run of this design (``run_ready``), so nothing is
simulated twice.
"""
from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

from app.lessons.edits import apply_edits
from app.lessons.model import Lesson, LessonError
from app.lessons.progress import LessonProgress
from app.lessons.reading import bundled_lessons, parse_lesson, read_lesson, start_preset
from core import PresetError, Result

from . import design_edits as de
from . import designing, student
from . import intents as it
from .panels.lesson import LessonState, bundled_titles

if TYPE_CHECKING:
    from .session import Session

__all__ = ["LessonState", "handlers", "follow", "run_ready", "resume"]
UPLOADED = "upload:"         # the class's key of an uploaded lesson, before its title


def handlers(s: Session) -> dict[type, Callable[[Any], Any]]:
    """The handler of each lesson intent, bound to the session."""
    table: dict[type, Callable[..., Any]] = {it.ChooseLesson: _choose, it.UploadLesson: _upload, it.LessonHint: _hint}
    return {**{k: partial(fn, s) for k, fn in table.items()}, **student.handlers(s, resume)}


def _start(s: Session, lesson: Lesson, key: str, step: int = 0) -> None:
    """Start lesson at step (0-based; a resumed lesson): the design is the start preset with the reference
    solutions of the steps before applied (where `lesson check` proves that step does not pass yet)."""
    try:
        p = start_preset(lesson)
        for done in lesson.steps[:step]:
            p = apply_edits(p, done.solution)
        p = de.validate(p.to_json())       # the browser's limits too
    except (LessonError, PresetError) as e:
        s.notify("Refused: lesson", "\n".join(e.errors), color="red", seconds=None)
        return
    s.lesson = LessonState(progress=LessonProgress(lesson, step=step, passed=list(range(step))), key=key)
    s.undo.push(s.preset)
    designing.set_design(s, p, loaded=True)
    student.record(s)
    follow(s)
    if step:
        s.notify("Lesson resumed", f"{lesson.title}: step {min(step, len(lesson.steps))} passed before.",
                 color="green", seconds=4)
    else:
        s.notify("Lesson started", lesson.title, color="green", seconds=4)


def resume(s: Session, key: str, step: int) -> None:
    """Resume the bundled lesson key at step, the student's place kept for the class (an uploaded lesson, or
    one no longer bundled, is not resumed)."""
    if key not in {p.stem for p in bundled_lessons()}:
        return
    try:
        lesson = read_lesson(key)
    except LessonError:
        return
    _start(s, lesson, key, max(0, min(step, len(lesson.steps))))


def _choose(s: Session, i: it.ChooseLesson) -> None:
    if i.name not in {stem for stem, _ in bundled_titles()}:     # only files found ourselves
        s.notify("Refused: lesson", "Unknown lesson.", color="red")
        return
    try:
        lesson = read_lesson(i.name)
    except LessonError as e:
        s.notify("Refused: lesson", "\n".join(e.errors[:12]), color="red", seconds=None)
        return
    _start(s, lesson, i.name)


def _upload(s: Session, i: it.UploadLesson) -> None:
    try:
        lesson = parse_lesson(i.content)
    except LessonError as e:
        s.notify(f"Refused: {i.name}", "The lesson was not started; the design is unchanged.\n"
                 + "\n".join(e.errors[:12]) + ("\n…" if len(e.errors) > 12 else ""), color="red", seconds=None)
        return
    _start(s, lesson, UPLOADED + lesson.title)


def _hint(s: Session, _: it.LessonHint) -> None:
    st = s.lesson
    h = None if st.progress is None else st.progress.hint()
    if h is None:
        s.notify("No more hints", "Every hint of this step is open.", color="blue", seconds=3)
        return
    st.hints.append(h)
    s.views.panels.lesson.show(st)


def _check(s: Session, st: LessonState) -> None:
    """Check the current step on the design, moving on while steps pass; a run check without this design's
    run waits for it."""
    pr = st.progress
    assert pr is not None
    passed: list[int] = []
    while pr.current is not None and not pr.needs_run(s.preset):
        n = pr.step
        st.verdict = pr.evaluate(s.preset)
        if st.verdict is None or not st.verdict.passed:
            break
        passed.append(n)
    if passed:
        st.passed_now, st.hints = passed, []
        student.record(s)
    st.waiting = pr.needs_run(s.preset)
    s.views.panels.lesson.show(st)


def follow(s: Session) -> None:
    """After the worker's intents: check the lesson's step once on a design it has not seen (a drag is
    checked when it ends)."""
    st = s.lesson
    if st.progress is None or st.seen is s.preset or s.view.held:
        return
    st.seen = s.preset
    try:
        _check(s, st)
    except Exception as e:      # a check must never break editing
        s.report("checking the lesson's step", e)


def run_ready(s: Session, res: Result) -> None:
    """The predictor's whole run of a design: its run quantities are remembered if the current step reads
    them (every design change asks for a new run, so none is missed); the step is checked again if it is this
    design's."""
    st = s.lesson
    if st.progress is None or not st.progress.needs_run(res.scenario.preset):     # a design-only step: no use
        return
    try:
        st.progress.evaluator.remember_run(res.scenario.preset, res)
        if st.waiting and not st.progress.needs_run(s.preset):
            _check(s, st)
    except Exception as e:      # a check must never stop the run
        s.report("checking the lesson's step on the predicted run", e)
