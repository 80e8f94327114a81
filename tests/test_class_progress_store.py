"""The class's progress database (app.lessons.progress_store) and the lecturer's table built from it
(app.lessons.class_table): rows kept and updated, WAL on, two processes writing at once lose nothing, a
new process (a restarted server) reads what the old one wrote, and the counts per step by hand."""
from __future__ import annotations

import csv
import io
import multiprocessing as mp
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from test_cli import fake_modules  # noqa: F401  (the fixture: app.gui faked)

from app.lessons.class_table import class_counts, counts_csv, held_back
from app.lessons.progress_store import MAX_NAME, ProgressStore, Row, StoreError, clean_name, rows_csv

ROOT = Path(__file__).resolve().parents[1]


def test_record_updates_one_row_per_student_and_lesson_and_keeps_the_best_step(tmp_path):
    db = ProgressStore(tmp_path / "c.sqlite")
    db.record("s1", "Ada", "lemma-1", "Lemma 1", 0, 2, when=100.0)
    db.record("s1", "Ada", "lemma-1", "Lemma 1", 2, 2, when=200.0)
    db.record("s1", "Ada", "lemma-1", "Lemma 1", 1, 2, when=300.0)      # restarted the lesson, got to step 2
    db.record("s1", "Ada", "schemes", "Schemes", 0, 3, when=250.0)
    db.record("s2", "", "lemma-1", "Lemma 1", 0, 2, when=150.0)
    rows = db.rows()
    assert [(r.student, r.lesson, r.step, r.best, r.updated) for r in rows] == [
        ("s1", "lemma-1", 1, 2, 300.0), ("s1", "schemes", 0, 0, 250.0), ("s2", "lemma-1", 0, 0, 150.0)]
    assert db.latest("s1") == Row("s1", "Ada", "lemma-1", "Lemma 1", 1, 2, 2, 300.0)
    assert db.latest("nobody") is None
    db.rename("s1", "  Ada\x00  Lovelace ")
    assert {r.name for r in db.rows("s1")} == {"Ada Lovelace"} and db.rows("s2")[0].name == ""


def test_the_database_is_in_wal_mode_and_made_on_the_first_write_only(tmp_path):
    path = tmp_path / "c.sqlite"
    db = ProgressStore(path)
    assert db.rows() == [] and not path.exists()          # reading makes no file
    db.check()
    assert not path.exists()
    db.record("s1", "", "lemma-1", "Lemma 1", 0, 2)
    assert db.journal_mode() == "wal"
    con = sqlite3.connect(path)                           # what any other program opening the file finds
    try:
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert con.execute("SELECT count(*) FROM progress").fetchone()[0] == 1
    finally:
        con.close()


def _writer(path: str, who: str, n: int, start) -> None:
    db = ProgressStore(path)
    start.wait()
    for k in range(n):
        db.record(f"{who}-{k}", who, "lemma-1", "Lemma 1", k % 3, 2)
        db.record("shared", who, "schemes", "Schemes", k % 4, 3)      # both processes on one row


@pytest.mark.slow
@pytest.mark.parametrize("fresh", [False, True], ids=["existing file", "both create the file"])
def test_two_processes_writing_at_once_lose_no_row(tmp_path, fresh):
    path = str(tmp_path / "c.sqlite")
    first = set() if fresh else {"first"}
    if not fresh:
        ProgressStore(path).record("first", "", "lemma-1", "Lemma 1", 0, 2)
    ctx = mp.get_context("spawn")
    start = ctx.Event()
    procs = [ctx.Process(target=_writer, args=(path, who, 150, start)) for who in ("a", "b")]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0]       # no 'database is locked' in either
    rows = ProgressStore(path).rows()
    mine = [r for r in rows if r.lesson == "lemma-1"]
    assert len(mine) == len(first) + 2 * 150
    assert {r.student for r in mine} == first | {f"{w}-{k}" for w in "ab" for k in range(150)}
    assert all(r.step == int(r.student.rsplit("-", 1)[1]) % 3 for r in mine if r.student != "first")
    shared = [r for r in rows if r.student == "shared"]
    assert len(shared) == 1 and shared[0].best == 3 and shared[0].step == 149 % 4


def _read_in_new_process(path: str) -> list:
    code = ("import sys; from app.lessons.progress_store import ProgressStore; "
            "print([(r.student, r.name, r.lesson, r.step, r.best) for r in ProgressStore(sys.argv[1]).rows()])")
    out = subprocess.run([sys.executable, "-c", code, path], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return eval(out.stdout)


def test_a_restarted_server_reads_the_rows_the_old_one_wrote(tmp_path):
    path = tmp_path / "c.sqlite"
    db = ProgressStore(path)
    db.record("s1", "Ada", "lemma-1", "Lemma 1", 1, 2)
    db.record("s2", "", "schemes", "Schemes", 3, 3)
    del db
    assert sorted(_read_in_new_process(str(path))) == [("s1", "Ada", "lemma-1", 1, 1), ("s2", "", "schemes", 3, 3)]


def test_check_names_the_path_and_the_problem(tmp_path):
    with pytest.raises(StoreError, match=r"nope.*its folder .* does not exist"):
        ProgressStore(tmp_path / "nope" / "c.sqlite").check()
    bad = tmp_path / "notes.txt"
    bad.write_text("these are not a database " * 100)
    with pytest.raises(StoreError, match=r"notes\.txt: not a usable progress database"):
        ProgressStore(bad).check()
    ProgressStore(tmp_path / "fine.sqlite").check()       # a new file in a writable folder


@pytest.mark.slow
def test_a_bad_class_db_on_the_command_line_exits_2_naming_the_option(tmp_path):
    p = subprocess.run([sys.executable, "-m", "app.cli", "serve", "--port", "0", "--class-db",
                        str(tmp_path / "missing" / "c.sqlite")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "--class-db:" in p.stderr and "does not exist" in p.stderr and "open" not in p.stdout


def test_names_are_cleaned_and_capped():
    assert clean_name("  Grace \n Hopper\t") == "Grace Hopper"
    assert len(clean_name("x" * 500)) == MAX_NAME


def _row(student, lesson, step, steps, title=None, when=1.0):
    return Row(student, "", lesson, title or lesson, step, steps, step, when)


def test_counts_per_step_and_the_step_that_holds_most_back_by_hand():
    rows = [_row("a", "L1", 0, 3), _row("b", "L1", 1, 3), _row("c", "L1", 1, 3), _row("d", "L1", 3, 3),
            _row("e", "L2", 0, 2), _row("a", "L2", 2, 2), _row("f", "L2", 0, 2), _row("g", "L2", 0, 2)]
    l1, l2 = class_counts(rows)
    assert (l1.lesson, l1.on, l1.finished, l1.students, l1.bottleneck) == ("L1", (1, 2, 0), 1, 4, 1)
    assert (l2.lesson, l2.on, l2.finished, l2.students, l2.bottleneck) == ("L2", (3, 0), 1, 4, 0)
    worst = held_back([l1, l2])
    assert worst is not None and worst[0].lesson == "L2" and worst[1] == 0
    tie = class_counts([_row("a", "L", 0, 2), _row("b", "L", 1, 2)])[0]
    assert tie.bottleneck == 0                                     # a tie: the earlier step
    assert class_counts([_row("a", "L", 2, 2)])[0].bottleneck is None and held_back([]) is None
    table = list(csv.reader(io.StringIO(counts_csv([l1]))))
    assert table == [["lesson", "title", "step", "students", "holds_most_back"], ["L1", "L1", "1", "1", "0"],
                     ["L1", "L1", "2", "2", "1"], ["L1", "L1", "3", "0", "0"], ["L1", "L1", "finished", "1", "0"]]


def test_csv_of_the_rows_has_utc_times_and_quotes_formula_cells():
    rows = [Row("s1", "=HYPERLINK(1)", "upload:+x", "@t", 1, 2, 1, 0.0)]
    got = list(csv.reader(io.StringIO(rows_csv(rows))))
    assert got[0] == ["student", "name", "lesson", "title", "step", "steps", "best", "updated"]
    assert got[1] == ["s1", "'=HYPERLINK(1)", "upload:+x", "'@t", "1", "2", "1", "1970-01-01T00:00:00Z"]


def test_serve_keeps_progress_beside_the_current_folder_unless_told(fake_modules, tmp_path, monkeypatch,  # noqa: F811
                                                                    capsys):
    from app.cli import main
    monkeypatch.chdir(tmp_path)
    assert main([]) == 0 and main(["serve"]) == 0
    c = fake_modules["classroom"]
    assert c.db == tmp_path / "formation-class.sqlite" and len(c.token) >= 16 and not c.db.exists()
    (tmp_path / "sub").mkdir()
    assert main(["serve", "--class-db", "sub/mine.sqlite"]) == 0
    assert fake_modules["classroom"].db == tmp_path / "sub" / "mine.sqlite"
    assert main(["serve", "--class-db", ""]) == 2
    assert "--class-db: an empty path" in capsys.readouterr().err
