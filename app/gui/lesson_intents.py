"""The Lesson tab's intents (handled by app.gui.lessoning), part of app.gui.intents.Intent."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ChooseLesson:
    """Start a bundled lesson (its file's stem, as listed in the Lesson tab) from its start preset."""
    name: str


@dataclass(frozen=True)
class UploadLesson:
    """Start an uploaded lesson file (name as the browser gave it, content bytes)."""
    name: str
    content: bytes


@dataclass(frozen=True)
class LessonHint:
    """Open the current step's next hint."""


@dataclass(frozen=True)
class StudentKnown:
    """The tab's student, as its browser keeps them (app.gui.student): id (random, made on the first visit),
    name ("" when anonymous)."""
    student: str
    name: str


@dataclass(frozen=True)
class SetStudentName:
    """The name the student typed in the Lesson tab ("" for anonymous)."""
    name: str
