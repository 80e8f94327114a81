"""A class's progress through the lessons, in an embedded SQLite database (stdlib sqlite3; issue 26 item 4).

One row per (student, lesson): the student's random id (kept in the browser), the name the student typed
("" when anonymous), the lesson's key (a bundled lesson's file stem, or ``upload:<title>``), its title, the
step being worked on (0-based; ``steps`` once every step passed), the furthest step reached, and when (Unix s).

Safe across ``serve --processes K`` and a lecture's forks: every operation opens its own connection
(nothing is shared across a fork or a thread), the database is in WAL mode (readers never block the one
writer) and waits up to BUSY_TIMEOUT_MS for another process's write instead of failing. The file is created
on the first write; reading a database that does not exist yet gives no rows.
"""
from __future__ import annotations

import contextlib
import csv
import io
import os
import sqlite3
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

BUSY_TIMEOUT_MS = 10_000
DEFAULT_NAME = "formation-class.sqlite"
MAX_NAME = 60                   # characters of a student's name kept
_SCHEMA = """CREATE TABLE IF NOT EXISTS progress (
    student TEXT NOT NULL, name TEXT NOT NULL, lesson TEXT NOT NULL, title TEXT NOT NULL,
    step INTEGER NOT NULL, steps INTEGER NOT NULL, best INTEGER NOT NULL, updated REAL NOT NULL,
    PRIMARY KEY (student, lesson))"""
_COLUMNS = ("student", "name", "lesson", "title", "step", "steps", "best", "updated")


class StoreError(Exception):
    """The progress database cannot be used (its path named in the message)."""


@dataclass(frozen=True)
class Row:
    """One student's place in one lesson: step 0-based (steps: finished), best the furthest step reached,
    updated in Unix s."""
    student: str
    name: str
    lesson: str
    title: str
    step: int
    steps: int
    best: int
    updated: float


def clean_name(name: str) -> str:
    """A typed name as kept: printable characters only, spaces squeezed, at most MAX_NAME characters."""
    return " ".join("".join(c for c in str(name) if c.isprintable()).split())[:MAX_NAME]


class ProgressStore:
    """The progress database at path (created on the first write)."""

    def __init__(self, path: str | os.PathLike[str]):
        self.path = Path(path)

    @contextlib.contextmanager
    def _connect(self, write: bool) -> Iterator[sqlite3.Connection]:
        con = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None)
        try:
            con.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
            if write:
                con.execute("PRAGMA journal_mode = WAL")     # kept in the file: every later connection has it
                con.execute(_SCHEMA)
                con.execute("BEGIN IMMEDIATE")                # the write lock now, waited for if busy
            yield con
            if write:
                con.execute("COMMIT")
        except BaseException:
            if con.in_transaction:
                con.execute("ROLLBACK")
            raise
        finally:
            con.close()

    def check(self) -> None:
        """Raise StoreError (naming the path and why) unless the database can be written here: an existing
        file must be an SQLite database of this kind, a new one's folder must exist and be writable."""
        if self.path.exists():
            try:
                with self._connect(write=True):
                    pass
            except sqlite3.Error as e:
                raise StoreError(f"{self.path}: not a usable progress database ({e})") from None
        elif not self.path.parent.is_dir():
            raise StoreError(f"{self.path}: its folder {self.path.parent} does not exist")
        elif not os.access(self.path.parent, os.W_OK):
            raise StoreError(f"{self.path}: its folder {self.path.parent} is not writable")

    def journal_mode(self) -> str:
        """The database's journal mode ('wal' once written)."""
        with self._connect(write=False) as con:
            return str(con.execute("PRAGMA journal_mode").fetchone()[0])

    def record(self, student: str, name: str, lesson: str, title: str, step: int, steps: int,
               when: float | None = None) -> None:
        """The student is at step (0-based; steps: finished) of lesson now (or at when, Unix s)."""
        when = time.time() if when is None else float(when)
        with self._connect(write=True) as con:
            con.execute("INSERT INTO progress VALUES (?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT (student, lesson) DO "
                        "UPDATE SET name = excluded.name, title = excluded.title, step = excluded.step, "
                        "steps = excluded.steps, best = max(best, excluded.step), updated = excluded.updated",
                        (student, clean_name(name), lesson, title, int(step), int(steps), int(step), when))

    def rename(self, student: str, name: str) -> None:
        """The student's name, on every row of theirs."""
        with self._connect(write=True) as con:
            con.execute("UPDATE progress SET name = ? WHERE student = ?", (clean_name(name), student))

    def rows(self, student: str | None = None) -> list[Row]:
        """Every row (or one student's), the latest first."""
        if not self.path.exists():
            return []
        try:
            with self._connect(write=False) as con:
                where, args = ("WHERE student = ?", (student,)) if student is not None else ("", ())
                got = con.execute(f"SELECT {', '.join(_COLUMNS)} FROM progress {where} "
                                  "ORDER BY updated DESC, lesson, student", args).fetchall()
        except sqlite3.OperationalError as e:
            if "no such table" in str(e):          # created, never written yet
                return []
            raise
        return [Row(*r) for r in got]

    def latest(self, student: str) -> Row | None:
        """The student's row updated last (None: no progress kept)."""
        rows = self.rows(student)
        return rows[0] if rows else None


def rows_csv(rows: list[Row]) -> str:
    """The rows as CSV (updated as ISO 8601 UTC; a cell that a spreadsheet would read as a formula is quoted
    with a leading apostrophe)."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(_COLUMNS)
    for r in rows:
        w.writerow([*map(safe_cell, (r.student, r.name, r.lesson, r.title)), r.step, r.steps, r.best,
                    time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(r.updated))])
    return out.getvalue()


def safe_cell(text: str) -> str:
    return "'" + text if text[:1] in ("=", "+", "-", "@", "\t", "\r") else text
