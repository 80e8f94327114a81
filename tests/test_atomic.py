"""Results and saved presets are written atomically (a temporary file, then a rename), and the command
line never overwrites an earlier run's files without --force."""
from __future__ import annotations

import contextlib
import io
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import core
from core import preset_io as cp

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "presets" / "paper-section-vi.json"
RESULT_FILES = ("summary.json", "trajectory.csv", "trajectories.png", "velocities.png", "angular_velocities.png",
                "errors.png")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
OLD = b'{"old": "complete file"}\n'
NEW = b'{"new": "' + b"x" * 200_000 + b'"}\n'


def leftovers(folder: Path) -> list[str]:
    return sorted(f.name for f in folder.iterdir() if f.name.endswith(".tmp") or f.name.startswith("."))


# ---------------------------------------------------------------- atomic_write

def test_atomic_write_replaces_the_file(tmp_path):
    f = tmp_path / "a.json"
    f.write_bytes(OLD)
    cp.atomic_write(f, NEW)
    assert f.read_bytes() == NEW
    cp.atomic_write(f, "text ü")
    assert f.read_bytes() == "text ü".encode()
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("where", ["write", "fsync", "chmod", "replace", "interrupt"])
def test_failed_write_leaves_the_old_file(tmp_path, monkeypatch, where):
    """The write fails midway (disk full after half the bytes, fsync, rename, Ctrl-C): the old file is intact
    and no temporary file is left behind."""
    f = tmp_path / "a.json"
    f.write_bytes(OLD)
    real_fdopen = os.fdopen

    class HalfWriter:
        def __init__(self, fobj):
            self.f = fobj

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, data):
            self.f.write(data[: len(data) // 2])
            self.f.flush()
            raise OSError(28, "No space left on device")

        def __getattr__(self, name):
            return getattr(self.f, name)

    def boom(*a, **k):
        raise OSError(5, "Input/output error")

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    if where == "write":
        monkeypatch.setattr(cp.os, "fdopen", lambda *a, **k: HalfWriter(real_fdopen(*a, **k)))
    elif where == "fsync":
        monkeypatch.setattr(cp.os, "fsync", boom)
    elif where == "chmod":
        monkeypatch.setattr(cp.os, "chmod", boom)
    elif where == "replace":
        monkeypatch.setattr(cp.os, "replace", boom)
    else:
        monkeypatch.setattr(cp.os, "replace", interrupt)
    with pytest.raises((OSError, KeyboardInterrupt)):
        cp.atomic_write(f, NEW)
    monkeypatch.undo()
    assert f.read_bytes() == OLD
    assert leftovers(tmp_path) == []
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_failed_first_write_leaves_no_file(tmp_path, monkeypatch):
    f = tmp_path / "new.json"
    monkeypatch.setattr(cp.os, "replace", lambda *a: (_ for _ in ()).throw(OSError(5, "I/O error")))
    with pytest.raises(OSError):
        cp.atomic_write(f, NEW)
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


def test_the_write_goes_through_a_rename(tmp_path, monkeypatch):
    """The target is never opened for writing: only a temporary file in the same folder, then os.replace."""
    f = tmp_path / "a.json"
    f.write_bytes(OLD)
    seen = []
    real = os.replace

    def spy(src, dst):
        seen.append((Path(src), Path(dst)))
        assert Path(dst).read_bytes() == OLD            # the old file is complete up to the rename
        assert Path(src).read_bytes() == NEW            # the new one is complete before it
        real(src, dst)
    monkeypatch.setattr(cp.os, "replace", spy)
    cp.atomic_write(f, NEW)
    assert len(seen) == 1 and seen[0][1] == f and seen[0][0].parent == tmp_path and seen[0][0] != f


def test_file_modes(tmp_path):
    """mkstemp's temporary files are private (0600): a new file gets the usual mode, a replaced one keeps its."""
    mask = os.umask(0o022)
    os.umask(mask)
    f = tmp_path / "new.json"
    cp.atomic_write(f, OLD)
    assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~mask
    os.chmod(f, 0o640)
    cp.atomic_write(f, NEW)
    assert stat.S_IMODE(f.stat().st_mode) == 0o640


def test_symlink_is_replaced_not_followed(tmp_path):
    target = tmp_path / "elsewhere.txt"
    target.write_bytes(OLD)
    link = tmp_path / "summary.json"
    link.symlink_to(target)
    cp.atomic_write(link, NEW)
    assert not link.is_symlink() and link.read_bytes() == NEW
    assert target.read_bytes() == OLD


def test_save_preset_is_atomic_and_round_trips(tmp_path, monkeypatch):
    p = core.read_preset(PAPER)
    f = tmp_path / "saved.json"
    core.save_preset(p, f)
    assert core.read_preset(f) == p
    before = f.read_bytes()
    q = p.model_copy(update={"name": "changed"})
    monkeypatch.setattr(cp.os, "replace", lambda *a: (_ for _ in ()).throw(OSError(28, "disk full")))
    with pytest.raises(OSError):
        core.save_preset(q, f)
    monkeypatch.undo()
    assert f.read_bytes() == before and leftovers(tmp_path) == []


# ---------------------------------------------------------------- the command line's output folder

def run_main(*argv) -> tuple[int, str, str]:
    from app.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def snapshot(folder: Path) -> dict[str, bytes]:
    return {f.name: f.read_bytes() for f in sorted(folder.iterdir())}


def assert_complete(out: Path, steps: int, M: int = 5):
    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert s["steps"] == steps and s["followers"] == M
    rows = (out / "trajectory.csv").read_text(encoding="utf-8").splitlines()
    assert rows[0].startswith("t,robot,") and len(rows) == 1 + (steps + 1) * (M + 1)
    assert all(r.count(",") == 9 for r in rows)
    for name in RESULT_FILES[2:]:
        png = (out / name).read_bytes()
        assert png.startswith(PNG_MAGIC) and png[-8:-4] == b"IEND", name
    assert leftovers(out) == []


@pytest.fixture
def earlier_run(tmp_path, monkeypatch):
    monkeypatch.delenv("FORMATION_DESIGNER_DEBUG", raising=False)
    out = tmp_path / "out"
    rc, so, se = run_main("run", PAPER, "--out", out, "--duration", 0.5)
    assert rc == 0, se
    assert_complete(out, 5)
    return out


def test_run_refuses_a_folder_with_results(earlier_run):
    out = earlier_run
    (out / "notes.txt").write_text("mine")
    before = snapshot(out)
    mtimes = {f.name: f.stat().st_mtime_ns for f in out.iterdir()}
    rc, so, se = run_main("run", PAPER, "--out", out, "--duration", 1.0)
    assert rc == 2 and "--force" in se and str(out) in se and "Traceback" not in se
    assert snapshot(out) == before
    assert {f.name: f.stat().st_mtime_ns for f in out.iterdir()} == mtimes


@pytest.mark.parametrize("name", RESULT_FILES)
def test_any_one_result_file_is_enough_to_refuse(tmp_path, name):
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_bytes(OLD)
    rc, so, se = run_main("run", PAPER, "--out", out, "--duration", 0.5)
    assert rc == 2 and name in se
    assert snapshot(out) == {name: OLD}


def test_force_overwrites_and_keeps_other_files(earlier_run):
    out = earlier_run
    (out / "notes.txt").write_text("mine")
    rc, so, se = run_main("run", PAPER, "--out", out, "--duration", 1.0, "--force")
    assert rc == 0, se
    assert_complete(out, 10)
    assert (out / "notes.txt").read_text() == "mine"


def test_other_files_in_the_folder_are_never_touched(tmp_path):
    """A folder holding none of the run's files is used; what it holds stays as it was."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_bytes(OLD)
    (out / "summary.json.bak").write_bytes(OLD)
    rc, so, se = run_main("run", PAPER, "--out", out, "--duration", 0.5)
    assert rc == 0, se
    assert_complete(out, 5)
    assert (out / "notes.txt").read_bytes() == OLD and (out / "summary.json.bak").read_bytes() == OLD


def test_failed_write_during_forced_run_leaves_complete_files(earlier_run, monkeypatch):
    """The disk fills while --force rewrites a run: each file is the old one or the new one, never half."""
    out = earlier_run
    old = snapshot(out)
    real = os.replace

    def replace(src, dst):
        if Path(dst).name == "trajectory.csv":
            raise OSError(28, "No space left on device")
        real(src, dst)
    monkeypatch.setattr(cp.os, "replace", replace)
    rc, so, se = run_main("run", PAPER, "--out", out, "--duration", 1.0, "--force")
    monkeypatch.undo()
    assert rc != 0 and "Traceback" not in se
    assert (out / "trajectory.csv").read_bytes() == old["trajectory.csv"]
    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))   # complete JSON, old or new
    assert s["steps"] in (5, 10)
    assert leftovers(out) == []


def test_run_in_a_subprocess_refuses_then_forces(tmp_path):
    """The same through a real process: exit 2 and files byte-identical, then --force rewrites them."""
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("FORMATION_DESIGNER_DEBUG", None)

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "app.cli", *map(str, args)], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=300)
    out = tmp_path / "o"
    assert cli("run", PAPER, "--out", out, "--duration", 0.5).returncode == 0
    before = snapshot(out)
    p = cli("run", PAPER, "--out", out, "--duration", 0.5)
    assert p.returncode == 2 and "--force" in p.stderr and "Traceback" not in p.stderr
    assert snapshot(out) == before
    p = cli("run", PAPER, "--out", out, "--duration", 1.0, "--force")
    assert p.returncode == 0, p.stderr
    assert_complete(out, 10)


def test_write_failure_is_reported_not_called_a_bug(tmp_path, monkeypatch, capsys):
    """A disk-full error while writing results names the folder and the error, exit 1, no 'bug' claim."""
    import errno

    from app import cli
    from app.outputs import files as outputs

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "out" / "trajectory.csv"))
    monkeypatch.setattr(outputs, "write_trajectory", full)
    rc = cli.main(["run", str(PAPER), "--out", str(tmp_path / "out"), "--duration", "0.3"])
    err = capsys.readouterr().err
    assert rc == 1 and "No space left on device" in err and "bug" not in err and "Traceback" not in err
