"""The lecturer's Class view (issue 26 item 4): how many students are on each step of each lesson, which
step holds most of them back, and the table as CSV, read from the class's progress database.

It is behind a secret-token address like the lecture's (app.gui.lecture): a tab whose websocket path is
``/class-<token>`` gets this view instead of a designer session. Everything of it is added to that tab's own
panel (``client.gui``), never to the server's shared one, so nothing of it reaches a student's page. With
``serve --processes K`` every process has the same ClassSetup (token and database), so the view is served
whichever process the kernel hands the tab to.
"""
from __future__ import annotations

import threading

import viser

from app.lessons.class_access import PATH, ClassSetup
from app.lessons.class_table import LessonCounts, class_counts, counts_csv, held_back
from app.lessons.progress_store import ProgressStore, rows_csv

from .text import md_escape

__all__ = ["PATH", "ClassSetup", "ClassView", "table_md"]

REFRESH_S = 2.0           # s between two readings of the database while the view is open


def table_md(counts: list[LessonCounts]) -> str:
    """The Class view's text: per lesson a table of the students on each step, the step holding most back."""
    if not counts:
        return "No student has started a lesson yet."
    out = []
    worst = held_back(counts)
    if worst is not None:
        c, n = worst
        out.append(f"**Holds most students back:** step {n + 1} of *{md_escape(c.title)}* "
                   f"({c.on[n]} of {c.students}).")
    for c in counts:
        rows = [f"| {n + 1} | {k} |{' ← most held back here' if n == c.bottleneck else ''} |"
                for n, k in enumerate(c.on)]
        head = f"#### {md_escape(c.title)}\n\n{c.students} student(s)\n\n| step | students on it | |\n|---|---|---|\n"
        out.append(head + "\n".join(rows) + f"\n| finished | {c.finished} | |")
    return "\n\n".join(out)


class ClassView:
    """One lecturer's tab of the Class view: the table (markdown, re-read every REFRESH_S s while open) and
    two downloads (the table, every student's row)."""

    def __init__(self, client: viser.ClientHandle, store: ProgressStore):
        self.client, self.store = client, store
        gui = client.gui
        gui.add_markdown("### Class progress\n\nThe lessons of the students on this server (the Lesson tab): how "
                         "many are on each step. Keep this address to yourself.")
        self.table = gui.add_markdown("")
        self.csv = gui.add_button("Download the table (CSV)", icon=viser.Icon.DOWNLOAD)
        self.csv.on_click(lambda _: self.download_table())
        self.rows = gui.add_button("Download every student's row (CSV)", icon=viser.Icon.DOWNLOAD)
        self.rows.on_click(lambda _: self.download_rows())
        self._stop = threading.Event()
        self.refresh()
        threading.Thread(target=self._loop, daemon=True, name=f"class-view-{client.client_id}").start()

    def refresh(self) -> None:
        """Read the database and redraw the table (sent only when it changed)."""
        text = table_md(class_counts(self.store.rows()))
        if self.table.content != text:
            self.table.content = text

    def download_table(self) -> None:
        """Send the table (a row per lesson and step) as class-progress.csv."""
        self.client.send_file_download("class-progress.csv", counts_csv(class_counts(self.store.rows())).encode(),
                                       save_immediately=True)

    def download_rows(self) -> None:
        """Send every student's row (id, name, lesson, step, when) as class-students.csv."""
        self.client.send_file_download("class-students.csv", rows_csv(self.store.rows()).encode(),
                                       save_immediately=True)

    def _loop(self) -> None:
        while not self._stop.wait(REFRESH_S):
            try:
                self.refresh()
            except Exception:          # a database busy past its timeout, a tab closing: the next reading
                pass

    def close(self) -> None:
        """The tab closed: stop reading."""
        self._stop.set()
