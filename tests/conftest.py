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


# Markers (registered in pyproject.toml), given here by file and test so that the developer's loop
# (`pytest -m "not slow and not browser"`) and .ci/run's two steps (`-n 2 -m "not serial"`, then
# `-m serial` one at a time) need no edit of the test files: a new test in a browser file is a browser test.
SLOW = ("test_classroom.py", "test_orphans.py", "test_packaging.py", "test_soak.py",
        "test_load.py::test_twenty_sessions_concurrently",
        "test_sweep.py::test_sweep_on_a_dask_cluster_equals_direct_runs", "test_sweep.py::test_local_cluster_default_path",
        "test_atomic.py::test_run_in_a_subprocess_refuses_then_forces",
        "test_analysis.py::test_transient_gain_flags_string_unstable_chains",
        # >= ~10 s each on a loaded 2-core machine (measured, issue 25): command-line subprocesses, long runs
        *(f"test_cli.py::test_{n}" for n in (
            "exact_solver_option", "no_overwrite_without_force", "no_spanning_tree_runs_and_says_why",
            "paper_run_matches_published_numbers", "leader_straight_runs_and_says_why", "hold_is_flagged_diverged_early",
            "default_out_dir_is_out_slash_stem", "grid_preset_few_steps", "progress_bar_on_a_terminal",
            "exact_solver_option_uses_daqp", "hold_r1000_converges", "bad_input_run")),
        *(f"test_malformed.py::test_{n}" for n in (
            "cli_subprocess", "cli_rejects", "cli_batch_in_a_fresh_interpreter", "cli_check_subprocess_nonfinite_names_the_field")),
        *(f"test_gui_frugal.py::test_{n}" for n in (
            "prediction_workers_end_with_a_killed_server", "prediction_pool_runs_only_the_newest_request",
            "a_long_run_is_previewed_first_then_predicted_whole")),
        "test_safety.py::test_avoiding_presets_never_touch_in_trajectory_csv_and_still_form",
        "test_safety.py::test_cli_names_the_first_contact", "test_safety.py::test_cli_refuses_a_bad_section_and_writes_nothing",
        "test_network_paths.py::test_a_step_measures_the_state_itself_when_not_given_it",
        "test_security.py::test_cli_default_listens_on_loopback_without_warning",
        "test_security.py::test_api_default_listens_on_loopback_only",
        "test_network.py::test_same_seed_same_csv_other_seed_different",
        "test_qp.py::test_gpnn_matches_exact_on_10000_random_qps", "test_presets.py::test_1000_presets_run_a_few_steps",
        "test_gui_session.py::test_every_bundled_preset_loads",
        "test_gui_timeline.py::test_lost_pin_plays_to_the_end_without_a_divergence_stop",
        "test_share.py::test_run_writes_the_shared_files", "test_share.py::test_paper_figure_files",
        "test_malformed.py::test_cli_runs_the_1000_follower_benchmark_preset",
        "test_security.py::test_cli_other_host_only_when_asked_and_warns",
        "test_cli.py::test_paper_run_summary_is_strict_json", "test_cli.py::test_unknown_command_and_missing_argument",
        "test_cli.py::test_serve_validates_preset_first", "test_cli.py::test_writers_handle_1000_followers",
        "test_sweep.py::test_scheduler_that_does_not_answer",
        # issue 25: a session plays a whole run, out of the developer's loop
        "test_present.py::test_session_predicts_from_the_present_then_from_zero_after_reset",
        "test_lessons.py::test_lesson_check_passes_every_bundled_lesson")      # simulates each step (issue 26)
# timing-sensitive (their budgets assume the machine is not also running other tests) or heavy on it
# (test_classroom.py asserts behaviour only, with generous waits: it runs beside the others, issue 25)
SERIAL = ("test_orphans.py", "test_load.py", "test_soak.py",
          "test_gui_session.py::test_prediction_generation_drops_stale",     # failed once beside other tests
          "test_browser_scene.py")           # holds the page's animation frames: pixels of one exact frame
BROWSER_FIXTURES = {"browser", "tab"}


def _matches(item, names) -> bool:
    here = f"{item.path.name}::{item.name}"
    return any(here == n or here.startswith(n + "[") or item.path.name == n for n in names)


def pytest_collection_modifyitems(config, items):
    for item in items:
        browser = item.path.name.startswith("test_browser") or bool(BROWSER_FIXTURES & set(item.fixturenames)) \
            or item.get_closest_marker("browser") is not None
        if browser and item.get_closest_marker("browser") is None:
            item.add_marker(pytest.mark.browser)
        if _matches(item, SLOW) and item.get_closest_marker("slow") is None:
            item.add_marker(pytest.mark.slow)
        if browser or _matches(item, SERIAL):
            item.add_marker(pytest.mark.serial)
