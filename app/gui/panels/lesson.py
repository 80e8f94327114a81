"""The Lesson tab: the bundled lessons (or an uploaded one), the current step's instruction and the control it
concerns, a live check mark, hints on request, and once a step passes what to notice (docs/LESSONS.md)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache

import viser

from app.lessons.progress import LessonProgress, Verdict
from app.lessons.reading import bundled_lessons

from .. import intents as it
from ..text import md_escape
from .wiring import Wiring, set_if_changed

PASSED, FAILED, WAITING = "✓", "✗", "…"


def lesson_md(text: str) -> str:
    """A lesson's own markdown as shown: its emphasis and formulas kept, no raw HTML (a file from anywhere)."""
    return str(text).replace("&", "&amp;").replace("<", "&lt;")


@lru_cache(maxsize=1)
def bundled_titles() -> tuple[tuple[str, str], ...]:
    """(file stem, title) of each bundled lesson, read once (a title only: the tab validates the one chosen)."""
    out = []
    for path in bundled_lessons():
        try:
            title = str(json.loads(path.read_text(encoding="utf-8"))["title"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        out.append((path.stem, title))
    return tuple(out)


@dataclass
class LessonState:
    """A tab's lesson: its progress (None: no lesson), the last verdict on the current step, whether that
    step waits for the predicted run, the hints opened, the steps that passed at the last check (their
    notices shown), the design last checked (identity: checked once per design) and the lesson's key in the
    class's progress (a bundled lesson's file stem, or 'upload:<title>')."""
    progress: LessonProgress | None = None
    verdict: Verdict | None = None
    waiting: bool = False
    hints: list[str] = field(default_factory=list)
    passed_now: list[int] = field(default_factory=list)
    seen: object = None
    key: str = ""


def mark_text(st: LessonState) -> str:
    """The live check mark of the current step: passed, not yet (the comparisons that fail), or waiting."""
    pr = st.progress
    if pr is None:
        return ""
    if pr.finished:
        return f"{PASSED} **Lesson passed**: all {len(pr.lesson.steps)} steps."
    if st.waiting:
        return f"{WAITING} **Checking**: waiting for this design's predicted run."
    if st.verdict is None or st.verdict.passed:
        return f"{WAITING} **Checking** this design."
    return f"{FAILED} **Not yet**: " + "; ".join(md_escape(x) for x in st.verdict.failing)


def step_text(st: LessonState) -> str:
    """The current step: its number, the control it concerns, its instruction (the lesson's markdown)."""
    pr = st.progress
    if pr is None:
        return "Choose a lesson and press **Start lesson**: it loads its start design and checks each edit you make."
    step = pr.current
    if step is None:
        return "Every step passed. Choose another lesson, or keep exploring this design."
    return (f"#### Step {pr.step + 1} of {len(pr.lesson.steps)}\n\n*Where:* {md_escape(step.concerns)}\n\n"
            f"{lesson_md(step.instruction)}")


def notice_text(st: LessonState) -> str:
    """What to notice about the steps that passed at the last check."""
    pr = st.progress
    if pr is None or not st.passed_now:
        return ""
    return "\n\n".join(f"{PASSED} **Step {n + 1} passed.** Notice: {lesson_md(pr.lesson.steps[n].notice)}"
                       for n in st.passed_now)


class LessonPanel:
    """Handles: chooser (dropdown of the bundled lessons' titles), start (button), upload (upload button),
    about (markdown: title, goal), step (markdown), mark (markdown: the live check), notice (markdown),
    hint (button), hints (markdown)."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring):
        self.lessons = dict((title, stem) for stem, title in bundled_titles())
        titles = tuple(self.lessons) or ("(none found)",)
        self.chooser = gui.add_dropdown("Lesson", titles, initial_value=titles[0])
        self.start = gui.add_button("Start lesson", icon=viser.Icon.SCHOOL, disabled=not self.lessons)
        wiring.on_click(self.start, lambda ev: it.ChooseLesson(self.lessons[self.chooser.value]))
        self.upload = gui.add_upload_button("Start a lesson file", icon=viser.Icon.UPLOAD, mime_type="application/json",
                                            hint="A lesson JSON file (docs/LESSONS.md): checks are data, not code")
        self.upload.on_upload(wiring.callback(lambda ev: it.UploadLesson(ev.target.value.name,
                                                                         bytes(ev.target.value.content))))
        self.name = gui.add_text("Your name", "", hint="Optional: the lecturer's Class view "
                                 "counts your progress under it; leave it empty to stay anonymous")
        wiring.on_update(self.name, lambda ev: it.SetStudentName(str(ev.target.value)))
        self.about = gui.add_markdown("")
        self.notice = gui.add_markdown("")
        self.step = gui.add_markdown("")
        self.mark = gui.add_markdown("")
        self.hint = gui.add_button("Hint", icon=viser.Icon.BULB, disabled=True)
        wiring.on_click(self.hint, lambda ev: it.LessonHint())
        self.hints = gui.add_markdown("")
        self.show(LessonState())

    @property
    def upload_input_id(self) -> str:
        """The id of the page's file input behind the upload button (browser tests set files on it)."""
        return f"file_upload_{self.upload._impl.uuid}"

    def show_name(self, name: str) -> None:
        """The name the tab's browser kept for its student."""
        set_if_changed(self.name, "value", name)

    def show(self, st: LessonState) -> None:
        """Every handle from the tab's lesson state (only the properties that changed are sent)."""
        pr = st.progress
        about = "" if pr is None else f"### {md_escape(pr.lesson.title)}\n\n*Goal:* {md_escape(pr.lesson.goal)}"
        set_if_changed(self.about, "content", about)
        if pr is not None and pr.lesson.title in self.lessons:        # the chooser names the lesson being done
            set_if_changed(self.chooser, "value", pr.lesson.title)
        set_if_changed(self.notice, "content", notice_text(st))
        set_if_changed(self.step, "content", step_text(st))
        set_if_changed(self.mark, "content", mark_text(st))
        left = 0 if pr is None or pr.current is None else len(pr.current.hints) - pr.hints_shown
        set_if_changed(self.hint, "disabled", left <= 0)
        set_if_changed(self.hint, "label", f"Hint ({left} left)" if pr is not None and pr.current else "Hint")
        hints = "\n\n".join(f"**Hint {n + 1}.** {lesson_md(h)}" for n, h in enumerate(st.hints))
        set_if_changed(self.hints, "content", hints)
