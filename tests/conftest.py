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
