"""Reading a lesson: JSON text or file, or a bundled lesson's name; errors name the field
('steps[2].check.all[0].quantity: unknown quantity ...')."""
from __future__ import annotations

import json
import re
from pathlib import Path

from pydantic import ValidationError

from app.paths import bundled_dir, presets_dir
from core.preset import Preset, PresetError
from core.preset_io import parse_preset, read_preset

from .edits import apply_edits
from .model import MAX_LESSON_BYTES, Lesson, LessonError

LESSONS_PACKAGE = "formation_lessons"
_FIELD = re.compile(r"^(op|value|weight): (.*)$", re.S)


def lessons_dir() -> Path:
    """The folder of the bundled lessons: the installed package formation_lessons, else the checkout's
    lessons/."""
    return bundled_dir(LESSONS_PACKAGE, "lessons")


def bundled_lessons() -> list[Path]:
    """The bundled lesson files, by name."""
    return sorted(lessons_dir().glob("*.json"))


def _where(loc) -> str:
    out = ""
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _errors(err: ValidationError) -> list[str]:
    lines = []
    for e in err.errors(include_url=False)[:30]:
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key (not part of the lesson format)"
        where = _where(e["loc"])
        m = _FIELD.match(msg)          # a model check's message on one of its fields: name that field
        if m:
            where, msg = f"{where}.{m.group(1)}", m.group(2)
        lines.append(f"{where}: {msg}" if where else msg)
    return lines


def start_preset(lesson: Lesson) -> Preset:
    """The lesson's start design: a bundled preset by file name, or the inline preset."""
    if isinstance(lesson.start, str):
        name = lesson.start if lesson.start.endswith(".json") else lesson.start + ".json"
        path = presets_dir() / name
        if "/" in name or "\\" in name or not path.is_file():
            raise LessonError([f"start: no bundled preset {lesson.start!r}"])
        return read_preset(path)
    try:
        return parse_preset(lesson.start)
    except PresetError as e:
        raise LessonError([f"start.{x}" for x in e.errors]) from None


def parse_lesson(data) -> Lesson:
    """Validate a lesson (dict, JSON text or bytes): its format, its start preset, and that each step's
    reference solution, applied in order from the start, gives a valid preset. Raises LessonError."""
    if isinstance(data, (bytes, bytearray)):
        if len(data) > MAX_LESSON_BYTES:
            raise LessonError([f"file: larger than the limit of {MAX_LESSON_BYTES} bytes"])
        data = bytes(data).decode("utf-8", errors="replace")
    if isinstance(data, str):
        try:
            data = json.loads(data)
        except (json.JSONDecodeError, RecursionError) as e:
            raise LessonError([f"file: invalid JSON ({e})"]) from None
    if not isinstance(data, dict):
        raise LessonError([f"file: the top level must be a JSON object, got {type(data).__name__}"])
    try:
        lesson = Lesson.model_validate(data)
    except ValidationError as e:
        raise LessonError(_errors(e)) from None
    except RecursionError:
        raise LessonError(["file: nested too deeply"]) from None
    preset = start_preset(lesson)
    for n, step in enumerate(lesson.steps):
        try:
            preset = apply_edits(preset, step.solution)
        except PresetError as e:
            raise LessonError([f"steps[{n}].solution: {x}" for x in e.errors]) from None
    return lesson


def read_lesson(where) -> Lesson:
    """A lesson from a file path or a bundled lesson's name ('lemma-1' or 'lemma-1.json')."""
    p = Path(where)
    if not p.is_file():
        name = p.name if p.suffix == ".json" else p.name + ".json"
        if str(where) in (p.name, p.stem) and (lessons_dir() / name).is_file():
            p = lessons_dir() / name
        else:
            raise LessonError([f"file: {where} is neither a lesson file nor a bundled lesson "
                               f"({', '.join(b.stem for b in bundled_lessons())})"])
    if p.stat().st_size > MAX_LESSON_BYTES:
        raise LessonError([f"file: {p} is larger than the limit of {MAX_LESSON_BYTES} bytes"])
    return parse_lesson(p.read_bytes())
