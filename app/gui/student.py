"""Who a tab's student is, and their lesson progress kept for the class (issue 26 item 4).

A tab is identified by a random id that its browser keeps (viser's ``client.local_storage``, the page's
localStorage of this origin): read when the tab connects, made and stored on the first visit, so a reload
or a server restart finds the same student. The student may type a name in the Lesson tab (kept beside the
id); otherwise the tab is anonymous. Every change of the lesson's step is written to the designer's
progress database (``Designer.progress``, app.lessons.progress_store), and a tab whose student has a
bundled lesson under way resumes it at the step reached (app.gui.lessoning.resume).
"""
from __future__ import annotations

import logging
import secrets
import threading
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

from app.lessons.progress_store import ProgressStore, clean_name

from . import intents as it

if TYPE_CHECKING:
    from .session import Session

log = logging.getLogger(__name__)

KEY_ID, KEY_NAME = "formation-student", "formation-student-name"     # localStorage keys (viser prefixes them)
READ_TIMEOUT = 20.0          # s for the browser to answer a localStorage read


@dataclass
class StudentState:
    """The tab's student: id (None until the browser answered), the name typed ("" anonymous)."""
    id: str | None = None
    name: str = ""


def store(s: Session) -> ProgressStore | None:
    """The designer's progress database (None: progress is not kept, e.g. a designer built in a test)."""
    return getattr(s.designer, "progress", None)


def identify(s: Session) -> None:
    """Ask the tab's browser for its student id and name (in a thread of its own: the answer takes a round
    trip), then post StudentKnown to the session. Only for a tab of its own with progress kept."""
    storage = getattr(s.client, "local_storage", None)
    if storage is None or store(s) is None:
        return
    threading.Thread(target=_read, args=(s, storage), daemon=True, name=f"student-{s.client_id}").start()


def _read(s: Session, storage: Any) -> None:
    try:
        sid = storage.get_item(KEY_ID, timeout=READ_TIMEOUT)
        name = storage.get_item(KEY_NAME, timeout=READ_TIMEOUT) or ""
    except TimeoutError:         # a browser that does not answer: a student of this visit only
        sid, name = None, ""
    except Exception:            # the tab closed meanwhile
        return
    if not sid or len(sid) > 64:
        sid = secrets.token_urlsafe(12)
        try:
            storage.set_item(KEY_ID, sid)
        except Exception:
            return
    s.post(it.StudentKnown(sid, clean_name(name)))


def handlers(s: Session, resume: Callable[[Session, str, int], None]) -> dict[type, Any]:
    """The handler of each student intent, bound to the session; resume(s, lesson key, step): resume the
    student's lesson (app.gui.lessoning.resume)."""
    return {it.StudentKnown: partial(_known, s, resume), it.SetStudentName: partial(_rename, s)}


def _known(s: Session, resume: Callable[[Session, str, int], None], i: it.StudentKnown) -> None:
    s.student = StudentState(i.student, s.student.name or i.name)     # a name typed meanwhile wins
    s.views.panels.lesson.show_name(s.student.name)
    db = store(s)
    row = None if db is None else _safe(s, lambda: db.latest(i.student))
    if s.lesson.progress is not None:        # a lesson chosen before the browser answered: kept, and recorded
        record(s)
    elif row is not None:
        resume(s, row.lesson, row.step)


def _rename(s: Session, i: it.SetStudentName) -> None:
    name = clean_name(i.name)
    s.student.name = name
    try:
        s.client.local_storage.set_item(KEY_NAME, name)
    except Exception:
        pass
    db = store(s)
    if db is not None and s.student.id is not None:
        _safe(s, lambda: db.rename(s.student.id, name))


def record(s: Session) -> None:
    """Write the tab's place in its lesson (after a start, a resume or a step that passed)."""
    db, st = store(s), s.lesson
    if db is None or s.student.id is None or st.progress is None or not st.key:
        return
    pr = st.progress
    sid = s.student.id
    _safe(s, lambda: db.record(sid, s.student.name, st.key, pr.lesson.title, pr.step, len(pr.lesson.steps)))


def _safe(s: Session, fn):
    """fn() (a database call): a failure is logged and reported in the session, never breaks editing."""
    try:
        return fn()
    except Exception as e:
        s.report("keeping the class's progress", e)
        return None
