"""The lecturer's table of a class's progress (the Class view, app.gui.class_view): for each lesson, how many
students are on each step and how many finished, and the step that holds most of them back. Pure: rows
of app.lessons.progress_store in, counts out."""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass

from .progress_store import Row, safe_cell


@dataclass(frozen=True)
class LessonCounts:
    """One lesson's class: on[n] students working on step n (0-based), finished, and the step holding most
    of them back (None: nobody is stuck on a step; ties go to the earlier step)."""
    lesson: str
    title: str
    on: tuple[int, ...]
    finished: int

    @property
    def students(self) -> int:
        return sum(self.on) + self.finished

    @property
    def bottleneck(self) -> int | None:
        most = max(self.on, default=0)
        return None if most == 0 else self.on.index(most)


def class_counts(rows: list[Row]) -> list[LessonCounts]:
    """Each lesson's counts, the lessons by title (a lesson's step count: the largest its rows give)."""
    by: dict[str, list[Row]] = {}
    for r in rows:
        by.setdefault(r.lesson, []).append(r)
    out = []
    for key, rs in by.items():
        steps = max(r.steps for r in rs)
        on = [0] * steps
        for r in rs:
            if 0 <= r.step < steps:
                on[r.step] += 1
        title = max(rs, key=lambda r: r.updated).title
        out.append(LessonCounts(key, title, tuple(on), sum(r.step >= steps for r in rs)))
    return sorted(out, key=lambda c: (c.title, c.lesson))


def held_back(counts: list[LessonCounts]) -> tuple[LessonCounts, int] | None:
    """The (lesson, step) with the most students on it across the class (None: nobody on a step)."""
    best = None
    for c in counts:
        n = c.bottleneck
        if n is not None and (best is None or c.on[n] > best[0].on[best[1]]):
            best = (c, n)
    return best


def counts_csv(counts: list[LessonCounts]) -> str:
    """The table as CSV: a row per lesson and step (1-based; 'finished' last), its students, whether it is
    the step that holds the lesson's class back most."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(("lesson", "title", "step", "students", "holds_most_back"))
    for c in counts:
        for n, k in enumerate(c.on):
            w.writerow((safe_cell(c.lesson), safe_cell(c.title), n + 1, k, int(n == c.bottleneck)))
        w.writerow((safe_cell(c.lesson), safe_cell(c.title), "finished", c.finished, 0))
    return out.getvalue()
