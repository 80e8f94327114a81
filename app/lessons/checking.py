"""`formation-designer lesson check LESSON`: a lesson is valid, every step passes after its reference
solution (applied step by step from the start preset), and no step passes at its start."""
from __future__ import annotations

import argparse
import sys

from .edits import apply_edits
from .evaluate import Evaluator, failing
from .model import Lesson, LessonError
from .reading import read_lesson, start_preset


def check_lesson(lesson: Lesson, ev: Evaluator | None = None, say=None) -> list[str]:
    """The problems of a valid lesson ([] when every step is passable and none passes at its start);
    say(line): progress, one line per step."""
    ev = ev or Evaluator()
    preset = start_preset(lesson)
    problems = []
    for n, step in enumerate(lesson.steps):
        before, vals = ev.passes(step.check, preset)
        if before:
            problems.append(f"steps[{n}]: already passes at its start ({step.check.text()}; "
                            + ", ".join(f"{k} = {v!r}" for k, v in vals.items()) + ")")
        preset = apply_edits(preset, step.solution)
        after, vals = ev.passes(step.check, preset)
        if not after:
            problems.append(f"steps[{n}]: its reference solution does not pass: " + "; ".join(
                failing(step.check, vals)))
        if say is not None:
            say(f"step {n + 1}/{len(lesson.steps)}: {'ok' if after and not before else 'PROBLEM'}  "
                f"{step.check.text()}")
    return problems


def add_parser(sub) -> None:
    """The 'lesson' command and its 'check' subcommand, on the CLI's subparsers."""
    p = sub.add_parser("lesson", help="guided exercises: check a lesson file (docs/LESSONS.md)",
                       description="Lessons: guided exercises that check the student's own design.")
    ls = p.add_subparsers(dest="lesson_command", required=True)
    c = ls.add_parser("check", help="validate a lesson and prove every step passable by its reference solution")
    c.add_argument("lesson", help="a lesson JSON file, or a bundled lesson's name")


def run(args: argparse.Namespace) -> int:
    """Run 'lesson check': 0 when the lesson is sound, 2 with the problems on stderr otherwise."""
    try:
        lesson = read_lesson(args.lesson)
        problems = check_lesson(lesson, say=print)
    except LessonError as e:
        for line in e.errors:
            print(f"{args.lesson}: {line}", file=sys.stderr)
        return 2
    for line in problems:
        print(f"{args.lesson}: {line}", file=sys.stderr)
    if not problems:
        print(f"{lesson.title}: {len(lesson.steps)} steps, each passable by its reference solution, none "
              "passing at its start")
    return 2 if problems else 0
