""".ci/run's streams (issue 25 item 6): the soak runs in the background beside the static checks and the first
step; every test still runs, a failure anywhere gives a non-zero exit, and no process of the soak outlives it.

The script is run for real on stand-ins: its install lines are left out, and .venv/bin/{python,ruff,mypy,
lint-imports} are small shell scripts that sleep and exit as told, so what is checked is .ci/run's own logic.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CI = (ROOT / ".ci" / "run").read_text(encoding="utf-8")

# the stand-in python: `-m pytest ... tests/test_soak.py` is the soak stream, "not serial" the first step, the
# rest the serial step; each sleeps and exits as its variables say, and the soak writes its pid down first
STUB_PYTHON = """#!/usr/bin/env bash
case "$*" in
  *"--ignore=tests/test_soak.py"*) echo "serial step: $*"; sleep "${STEP2_S:-0}"; exit "${STEP2_RC:-0}";;
  *tests/test_soak.py*) echo $$ > "$SOAK_PID_FILE"; echo "soak: SOAK_RENDERING=$SOAK_RENDERING $*";
                        sleep "${SOAK_S:-0}"; exit "${SOAK_RC:-0}";;
  *"not serial"*) echo "first step: $*"; sleep "${STEP1_S:-0}"; exit "${STEP1_RC:-0}";;
esac
exit 99
"""


def _tree(tmp_path: Path) -> Path:
    """A copy of .ci/run without its install lines, beside stand-in tools in .venv/bin."""
    head, sep, tail = CI.partition("if [ ! -x /usr/bin/chromium ]")
    assert sep
    body = tail[tail.index("# The soak"):]
    (tmp_path / ".ci").mkdir()
    (tmp_path / ".ci" / "run").write_text(head + body)
    bin_ = tmp_path / ".venv" / "bin"
    bin_.mkdir(parents=True)
    (bin_ / "python").write_text(STUB_PYTHON)
    for tool in ("ruff", "mypy", "lint-imports"):
        (bin_ / tool).write_text('#!/usr/bin/env bash\nsleep "${STATIC_S:-0}"; exit "${STATIC_RC:-0}"\n')
    for f in bin_.iterdir():
        f.chmod(0o755)
    return tmp_path


def _run(tmp_path, timeout=60, **env):
    tree = _tree(tmp_path)
    e = {**os.environ, "SOAK_PID_FILE": str(tmp_path / "soak.pid"), **{k: str(v) for k, v in env.items()}}
    return subprocess.run(["bash", str(tree / ".ci" / "run")], capture_output=True, text=True, env=e,
                          timeout=timeout)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}").exists() and "Z" not in Path(f"/proc/{pid}/stat").read_text().split()[2]


def _soak_pid(tmp_path, timeout=10.0) -> int:
    f = tmp_path / "soak.pid"
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if f.exists() and f.read_text().strip():
            return int(f.read_text())
        time.sleep(0.05)
    raise AssertionError("the soak stream never started")


def test_every_test_runs_in_one_of_the_streams():
    """What the serial step leaves out is exactly what the soak stream runs, and that is the soak."""
    ignored = re.findall(r"--ignore=(\S+)", CI)
    soak_line = next(line for line in CI.splitlines() if "setsid" in line and "pytest" in line)
    assert ignored == ["tests/test_soak.py"]
    assert soak_line.rstrip().endswith("&") and " tests/test_soak.py " in soak_line
    assert 'SOAK_RENDERING=0' in CI and "SOAK_SECONDS" not in CI         # the full 600 s, its page not drawing


def test_all_pass_and_the_soak_runs_beside_the_first_step(tmp_path):
    t0 = time.monotonic()
    r = _run(tmp_path, SOAK_S=4, STEP1_S=4)
    assert r.returncode == 0, r.stdout + r.stderr
    assert time.monotonic() - t0 < 7.5           # the 4 s soak and the 4 s first step at once, not one after another
    out = r.stdout
    assert out.index("first step:") < out.index("the soak stream") < out.index("soak: SOAK_RENDERING=0") \
        < out.index("serial step:")              # the soak's output is shown once it ended, before the serial step


@pytest.mark.parametrize("env, rc", [({"SOAK_RC": 3}, 3), ({"STEP1_RC": 1}, 1), ({"STEP2_RC": 2}, 2),
                                     ({"SOAK_RC": 3, "STEP2_RC": 2}, 2)])
def test_a_failure_anywhere_is_a_failed_run(tmp_path, env, rc):
    r = _run(tmp_path, **env)
    assert r.returncode == rc, r.stdout + r.stderr
    assert "serial step:" in r.stdout            # a failed soak or first step still lets the serial step run


def test_a_failed_static_check_ends_the_soak(tmp_path):
    r = _run(tmp_path, STATIC_RC=1, STATIC_S=1, SOAK_S=60)       # (1 s: the soak has written its pid down)
    assert r.returncode == 1
    pid = _soak_pid(tmp_path)
    time.sleep(0.5)
    assert not _alive(pid), "the soak outlived .ci/run"


def test_term_to_the_script_ends_the_soak(tmp_path):
    tree = _tree(tmp_path)
    e = {**os.environ, "SOAK_PID_FILE": str(tmp_path / "soak.pid"), "SOAK_S": "60", "STEP1_S": "1"}
    p = subprocess.Popen(["bash", str(tree / ".ci" / "run")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env=e, text=True)
    pid = _soak_pid(tmp_path)
    time.sleep(2.0)                              # the first step has ended: the script waits for the soak
    assert _alive(pid)
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=10) == 143
    time.sleep(0.5)
    assert not _alive(pid), "the soak outlived .ci/run"
