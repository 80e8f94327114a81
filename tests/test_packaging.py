"""A non-editable install ships the bundled presets: installed with pip (no dependencies, no build
isolation: the environment's setuptools builds it offline) into a temporary folder, the installed copy,
run from a folder outside the repository, finds presets/ through app.paths and its command line runs
and checks the paper's preset."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# what the build needs (pyproject's [tool.setuptools] packages and the readme it names)
SOURCES = ("pyproject.toml", "README.md", "core", "app", "presets", "lessons")
FIGURES = ("trajectories.png", "velocities.png", "angular_velocities.png", "errors.png")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(site folder of the installed copy, environment that imports it, a working folder outside the repo)."""
    base = tmp_path_factory.mktemp("packaging")
    src = base / "src"          # a copy, so the build writes its build/ and egg-info there, not in the checkout
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=ignore)
        else:
            shutil.copy2(ROOT / name, src / name)
    site = base / "site"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                        "--no-index", "--no-cache-dir", "--disable-pip-version-check", "--target", str(site),
                        str(src)], capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stdout + p.stderr
    env = {**os.environ, "PYTHONPATH": str(site)}
    env.pop("FORMATION_DESIGNER_DEBUG", None)
    work = base / "work"
    work.mkdir()
    return site, env, work


def py(installed, *args, code=None, timeout=120):
    site, env, work = installed
    argv = [sys.executable, *(["-c", code] if code is not None else []), *map(str, args)]
    return subprocess.run(argv, cwd=work, env=env, capture_output=True, text=True, timeout=timeout)


def inside(path, folder) -> bool:
    return Path(path).resolve().is_relative_to(Path(folder).resolve())


def installed_paper(installed) -> Path:
    p = py(installed, code="import app.paths; print(app.paths.default_preset())")
    assert p.returncode == 0, p.stderr
    return Path(p.stdout.strip())


def test_installed_copy_finds_bundled_presets(installed):
    site, _, _ = installed
    p = py(installed, code="import json, app, core, app.paths as ap; d = ap.presets_dir(); print(json.dumps("
                           "{'app': app.__file__, 'core': core.__file__, 'dir': str(d), "
                           "'default': str(ap.default_preset()), 'files': sorted(f.name for f in d.glob('*.json'))}))")
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout)
    assert inside(got["app"], site), f"imported the checkout, not the installed copy: {got['app']}"
    assert inside(got["core"], site), got["core"]
    assert inside(got["dir"], site), got["dir"]
    assert not inside(got["dir"], ROOT), got["dir"]
    assert "paper-section-vi.json" in got["files"]
    assert Path(got["default"]) == Path(got["dir"]) / "paper-section-vi.json"
    bundled = sorted(f.name for f in (ROOT / "presets").glob("*.json"))
    assert got["files"] == bundled, "every presets/*.json ships"
    assert (site / "bin" / "formation-designer").is_file(), "console script installed"


def test_installed_cli_runs_bundled_preset(installed):
    site, _, work = installed
    paper = installed_paper(installed)
    assert inside(paper, site), paper
    out = work / "out"
    p = py(installed, "-m", "app.cli", "run", paper, "--duration", 0.5, "--out", out)
    assert p.returncode == 0, p.stderr
    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert s["steps"] == 5 and s["followers"] == 5
    assert (out / "trajectory.csv").is_file()
    for name in FIGURES:
        assert (out / name).stat().st_size > 0, name


def test_installed_cli_checks_bundled_preset(installed):
    paper = installed_paper(installed)
    p = py(installed, "-m", "app.cli", "check", paper)
    assert p.returncode == 0, p.stderr
    assert "valid preset" in p.stdout


def test_installed_designer_serves_bundled_presets(installed):
    # serve() opens the installed paper preset; the Presets tab lists the installed files
    site, _, _ = installed
    code = ("import json, app.gui as g, app.gui.design_edits as de\n"
            "d = g.serve(port=0, block=False)\n"
            "try:\n"
            "    print(json.dumps({'gui': g.__file__, 'preset': d.preset.name, 'default': str(de.DEFAULT_PRESET),\n"
            "                      'bundled': [str(p) for _, p in de.bundled_presets()]}))\n"
            "finally:\n"
            "    d.stop()\n")
    p = py(installed, code=code)
    assert p.returncode == 0, p.stderr
    got = json.loads(next(ln for ln in p.stdout.splitlines() if ln.startswith("{")))
    assert inside(got["gui"], site) and inside(got["default"], site), got
    assert got["preset"] == "Paper, Section VI"
    assert len(got["bundled"]) >= 10 and all(inside(b, site) for b in got["bundled"]), got["bundled"]


def test_installed_copy_ships_and_checks_the_bundled_lessons(installed):
    """The lessons ship like the presets (formation_lessons) and `lesson check NAME` finds them installed."""
    site, _, _ = installed
    p = py(installed, code="import json, app.lessons.reading as r; print(json.dumps({'dir': str(r.lessons_dir()), "
                           "'files': [f.name for f in r.bundled_lessons()]}))")
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout)
    assert inside(got["dir"], site) and not inside(got["dir"], ROOT), got["dir"]
    assert got["files"] == sorted(f.name for f in (ROOT / "lessons").glob("*.json")) and len(got["files"]) >= 6
    p = py(installed, "-m", "app.cli", "lesson", "check", "heading-loop-hold", timeout=300)
    assert p.returncode == 0, p.stderr
    assert "none passing at its start" in p.stdout
