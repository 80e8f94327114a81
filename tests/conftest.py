import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
PRESETS = ROOT / "presets"
PAPER = PRESETS / "paper-section-vi.json"


@pytest.fixture(scope="session")
def paper():
    import core
    return core.load_preset(PAPER)


@pytest.fixture(scope="session")
def paper_run(paper):
    import core
    return core.simulate(paper)


# CI runs the property tests derandomized, so a submission is judged on a repeatable set of examples;
# locally they explore new examples each run.
from hypothesis import settings as _hsettings  # noqa: E402

_hsettings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if __import__("os").environ.get("CI"):
    _hsettings.load_profile("ci")


# Browser fixtures, one designer and one Chromium per test module (Debian chromium via Playwright).
@pytest.fixture(scope="module")
def designer():
    from app.gui import serve
    d = serve(port=0, block=False)
    yield d
    d.stop()


@pytest.fixture(scope="module")
def browser():
    import os

    from browser_util import CHROMIUM, launch_browser
    try:
        from playwright import sync_api
    except ImportError:
        pytest.skip("playwright is not installed")
    if not os.path.exists(CHROMIUM):
        pytest.skip("no /usr/bin/chromium")
    with sync_api.sync_playwright() as pw:
        b = launch_browser(pw)
        yield b
        b.close()


@pytest.fixture(scope="module")
def tab(browser, designer):
    """One page (and its server-side session) shared by a module's tests."""
    from browser_util import open_page
    page, session = open_page(browser, designer)
    yield page, session
    page.context.close()


# No test leaves a process behind (issue 25): every process the session starts inherits SESSION_MARK in its
# environment, so even one whose parent died (adopted by init) is found at the end. The session's own
# multiprocessing helpers (forkserver, resource tracker) end with it and are not counted.
SESSION_MARK = "FORMATION_DESIGNER_TEST_SESSION"
LEFTOVER_GRACE_S = 10.0
_session: list = []


def pytest_configure(config):
    import os
    import uuid
    os.environ.setdefault(SESSION_MARK, uuid.uuid4().hex)     # xdist workers inherit the controller's


def pytest_sessionstart(session):
    _session.append(session)


def _own_helpers() -> tuple[int, ...]:
    from multiprocessing import forkserver, resource_tracker
    pids = (getattr(forkserver._forkserver, "_forkserver_pid", None),
            getattr(resource_tracker._resource_tracker, "_pid", None))
    return tuple(p for p in pids if p)


def pytest_unconfigure(config):
    import os
    if os.environ.get("PYTEST_XDIST_WORKER") or not _session:    # the controller looks, once its workers ended
        return
    from proc_util import describe, kill_all, wait_gone
    left = wait_gone(SESSION_MARK, os.environ[SESSION_MARK], LEFTOVER_GRACE_S, exclude=_own_helpers())
    if left:
        lines = describe(left)
        kill_all(left)
        tr = config.pluginmanager.get_plugin("terminalreporter")
        msg = f"{len(left)} process(es) started by the tests were still running {LEFTOVER_GRACE_S:g} s after the " \
              "end (now killed):\n  " + "\n  ".join(lines)
        if tr is not None:
            tr.write_line(msg, red=True)
        else:
            print(msg)
        _session[0].exitstatus = 1
