"""The command line logs through `logging` on stderr (issue 24): --quiet leaves only problems, --verbose adds
the debug lines; what the user must read (a run's result, the URL to open) stays on stdout either way."""
from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from app import logs
from app.cli import main

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "presets" / "paper-section-vi.json"


@pytest.fixture(autouse=True)
def _default_log(monkeypatch):
    """Each test's set-up undone after it: the default level again, nothing verbose handed to later
    subprocesses through the environment."""
    monkeypatch.delenv(logs.ENV, raising=False)
    yield
    logs.setup()
    os.environ.pop(logs.ENV, None)


def test_levels_of_the_flags():
    assert logs.level() == logging.INFO
    assert logs.level(verbose=True) == logging.DEBUG
    assert logs.level(quiet=True) == logging.WARNING


def test_setup_replaces_its_handler_and_leaves_others(capsys):
    import io
    first, second = io.StringIO(), io.StringIO()
    other = logging.getLogger("app.test_logging")
    logs.setup(quiet=True, stream=first)
    other.info("hidden")
    other.warning("shown once")
    logs.setup(verbose=True, stream=second)
    other.debug("details")
    assert first.getvalue() == "app.test_logging: shown once\n"
    assert "DEBUG app.test_logging: details" in second.getvalue() and "shown once" not in second.getvalue()
    assert len([h for h in logging.getLogger("app").handlers if h.get_name() == "formation-designer"]) == 1


def test_the_default_handler_writes_to_stderr_as_it_is_now(monkeypatch):
    """A server thread logging after a caller's captured stderr was closed (a test's, as seen in CI's
    'Logging error' tracebacks) writes to the stderr of now, with no error."""
    import io
    old, new = io.StringIO(), io.StringIO()
    monkeypatch.setattr(sys, "stderr", old)
    logs.setup()
    old.close()
    monkeypatch.setattr(sys, "stderr", new)
    errors: list[BaseException] = []
    monkeypatch.setattr(logging, "raiseExceptions", True)
    monkeypatch.setattr(logging.Handler, "handleError", lambda self, record: errors.append(sys.exc_info()[1]))
    logging.getLogger("app.test_logging").info("after the swap")
    assert new.getvalue() == "app.test_logging: after the swap\n" and not errors


@pytest.mark.parametrize("flag", ["--quiet", "--verbose", None])
def test_run_logs_by_the_flags_and_prints_its_result(flag, tmp_path, capsys):
    args = ["run", str(PAPER), "--duration", "0.2", "--out", str(tmp_path / "o")] + ([flag] if flag else [])
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert "Result:" in out and "Wrote " in out          # the result is on stdout whatever the flags
    if flag == "--quiet":
        assert err == ""
    elif flag == "--verbose":
        assert "DEBUG app.cli.run: simulating Paper, Section VI: 5 followers, 2 steps" in err
        assert f"DEBUG app.cli.run: wrote {tmp_path / 'o' / 'summary.json'}" in err
    else:
        assert "DEBUG" not in err and "simulating" not in err


def test_flags_before_or_after_the_command(capsys):
    assert main(["-v", "check", str(PAPER)]) == 0
    out, err = capsys.readouterr()
    assert "valid preset" in out and "DEBUG app.cli.check:" in err
    assert main(["check", str(PAPER), "-q"]) == 0
    out, err = capsys.readouterr()
    assert "valid preset" in out and err == ""
    with pytest.raises(SystemExit) as e:
        main(["check", str(PAPER), "-q", "-v"])
    assert e.value.code == 2 and "not allowed with" in capsys.readouterr().err


def _serve(*flags: str, timeout: float = 120.0) -> tuple[str, str]:
    """Start `serve --port 0 --processes 1 FLAGS`, wait for the URL on stdout, stop it with Ctrl-C;
    (stdout, stderr)."""
    proc = subprocess.Popen([sys.executable, "-u", "-m", "app.cli", "serve", "--port", "0", "--processes", "1",
                             *flags], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    got = threading.Event()

    def reader():
        assert proc.stdout is not None
        for ln in proc.stdout:
            lines.append(ln)
            if "Formation Designer: open" in ln:
                got.set()
        got.set()
    t = threading.Thread(target=reader, daemon=True)
    t.start()
    try:
        assert got.wait(timeout), "the server did not start"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    t.join(10)
    return "".join(lines), err


@pytest.mark.slow
def test_serve_quiet_keeps_the_url_and_verbose_shows_debug_lines():
    out, err = _serve("--quiet")
    assert "Formation Designer: open http://127.0.0.1:" in out
    assert "app.gui.launch" not in err and "Stopping." not in err
    out, err = _serve("--verbose")
    assert "Formation Designer: open http://127.0.0.1:" in out
    assert "DEBUG app.gui.launch: starting the designer on 127.0.0.1:0" in err
    assert "INFO app.gui.launch: Stopping." in err
