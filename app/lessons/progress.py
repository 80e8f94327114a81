"""A student's way through a lesson, without any GUI: the current step, its check re-evaluated on the
student's own design after every edit (and when a whole run of it is known), hints on request, and moving
on once the step passes. The page's Lesson tab drives this (app.gui.lessoning)."""
from __future__ import annotations

from dataclasses import dataclass, field

from core.preset import Preset

from .evaluate import Evaluator, failing
from .model import Lesson, Step
from .quantities import QUANTITIES


@dataclass
class Verdict:
    """The current step's check on a design: passed, the values read, the comparisons that fail."""
    passed: bool
    values: dict
    failing: list[str]


@dataclass
class LessonProgress:
    """Where a student is in a lesson: step index (len(steps) when finished), hints shown of the current
    step, and the steps passed."""
    lesson: Lesson
    evaluator: Evaluator = field(default_factory=Evaluator)
    step: int = 0
    hints_shown: int = 0
    passed: list[int] = field(default_factory=list)

    @property
    def finished(self) -> bool:
        """Whether every step has passed."""
        return self.step >= len(self.lesson.steps)

    @property
    def current(self) -> Step | None:
        """The step being worked on (None once finished)."""
        return None if self.finished else self.lesson.steps[self.step]

    def hint(self) -> str | None:
        """Reveal the next hint of the current step (None when there is none left)."""
        step = self.current
        if step is None or self.hints_shown >= len(step.hints):
            return None
        self.hints_shown += 1
        return step.hints[self.hints_shown - 1]

    def needs_run(self, design: Preset) -> bool:
        """Whether the current step's check reads a run quantity that is not known yet for design (evaluate
        would simulate it: the page waits for its predicted run instead)."""
        step = self.current
        return step is not None and any(QUANTITIES[n].run for n in step.check.quantities()) \
            and not self.evaluator.has_run(design)

    def evaluate(self, design: Preset, result=None) -> Verdict | None:
        """Re-evaluate the current step on the student's design (result: a whole run of it, if known, so
        run quantities need no new simulation). On a pass, move to the next step (its notice is the passed
        step's). None once finished."""
        step = self.current
        if step is None:
            return None
        if result is not None:
            self.evaluator.remember_run(design, result)
        ok, vals = self.evaluator.passes(step.check, design)
        if ok:
            self.passed.append(self.step)
            self.step += 1
            self.hints_shown = 0
        return Verdict(ok, vals, [] if ok else failing(step.check, vals))
