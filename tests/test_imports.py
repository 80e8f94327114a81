"""The layering, read from the source with ast (the same rules as the import-linter contracts in
pyproject.toml, without needing import-linter):

- core/ is the pure engine: nothing under core/ imports viser, app, dask, distributed, pandas or pyarrow, nor
  leaves core by a relative import;
- app/gui/live.py, app/gui/predictor.py and any module under app/gui/ whose docstring says "no viser"
  do not import viser;
- the GUI's panels (app/gui/panels.py or app/gui/panels/) do not import app.gui.session.

Every import counts, also one inside a function or under TYPE_CHECKING.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def module_parts(path: Path, root: Path) -> list[str]:
    """Dotted name of a source file as a list: core/graph.py -> [core, graph], app/gui/__init__.py -> [app, gui]."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    return parts[:-1] if parts[-1] == "__init__" else parts


def imports(path: Path, root: Path) -> list[tuple[int, str, str]]:
    """(line, absolute module imported, the statement as written) for every import in the file.

    `from X import a` yields X and X.a (a may be a submodule); a relative import is resolved against the
    file's package; one that climbs above the top-level package yields the name '..' + what it names.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module_parts(path, root)
    if path.name != "__init__.py":
        package = package[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append((node.lineno, a.name, f"import {a.name}"))
        elif isinstance(node, ast.ImportFrom):
            written = f"from {'.' * node.level}{node.module or ''} import {', '.join(a.name for a in node.names)}"
            if node.level == 0:
                base = node.module or ""
            elif node.level - 1 < len(package):
                base = ".".join(package[:len(package) - (node.level - 1)] + ([node.module] if node.module else []))
            else:                           # climbs out of the top-level package
                base = ".." + (node.module or "")
            out.append((node.lineno, base, written))
            out += [(node.lineno, f"{base}.{a.name}", written) for a in node.names if a.name != "*"]
    return out


def names(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def offending(files, root: Path, forbidden: tuple[str, ...], allowed_root: str | None = None) -> list[str]:
    """'file:line: statement (imports M)' for each import of a forbidden module (or, with allowed_root,
    each relative import resolving outside that package)."""
    bad = []
    for f in files:
        seen = set()
        for line, mod, written in imports(f, root):
            why = next((p for p in forbidden if names(mod, p)), None)
            if why is None and allowed_root is not None and written.startswith("from .") and \
                    not names(mod, allowed_root):
                why = f"outside {allowed_root}"
            if why is not None and (line, written) not in seen:
                seen.add((line, written))
                bad.append(f"{f.relative_to(root)}:{line}: {written}  (imports {mod}; forbidden: {why})")
    return bad


CORE_FORBIDDEN = ("viser", "app", "dask", "distributed", "pandas", "pyarrow")
MAX_LOOSE_APP_MODULES = 4       # issue 24: app/ is packages by job, with at most a handful of loose modules


def loose_app_modules(root: Path) -> list[str]:
    """The modules at app/'s top level other than its __init__."""
    return sorted(p.name for p in (root / "app").glob("*.py") if p.name != "__init__.py")


def core_files(root: Path) -> list[Path]:
    return sorted((root / "core").rglob("*.py"))


def viser_free_files(root: Path) -> list[Path]:
    gui = root / "app" / "gui"
    if not gui.is_dir():
        return []
    named = [gui / "live.py", gui / "predictor.py"]
    said = [f for f in gui.rglob("*.py")
            if "no viser" in (ast.get_docstring(ast.parse(f.read_text(encoding="utf-8"))) or "").lower()]
    return sorted({f for f in named + said if f.is_file()})


def panel_files(root: Path) -> list[Path]:
    gui = root / "app" / "gui"
    return sorted([gui / "panels.py"] if (gui / "panels.py").is_file() else []) + \
        sorted((gui / "panels").rglob("*.py") if (gui / "panels").is_dir() else [])


def check_core(root: Path) -> list[str]:
    return offending(core_files(root), root, CORE_FORBIDDEN, allowed_root="core")


def check_viser_free(root: Path) -> list[str]:
    return offending(viser_free_files(root), root, ("viser",))


def check_panels(root: Path) -> list[str]:
    return offending(panel_files(root), root, ("app.gui.session",))


# ---------------------------------------------------------------- the project


def test_core_imports_neither_viser_nor_app():
    assert core_files(ROOT), "no files under core/"
    bad = check_core(ROOT)
    assert not bad, f"core/ must stay the pure engine (none of {', '.join(CORE_FORBIDDEN)}):\n" + "\n".join(bad)


def test_app_is_packages_by_job_with_few_loose_modules():
    loose = loose_app_modules(ROOT)
    assert len(loose) <= MAX_LOOSE_APP_MODULES, f"app/ has {len(loose)} loose modules: {', '.join(loose)}"
    for pkg in ("cli", "gui", "outputs", "sweeps", "bench", "classroom"):
        init = ROOT / "app" / pkg / "__init__.py"
        assert init.is_file(), f"app/{pkg}/ is not a package"
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8")))
        assert doc, f"app/{pkg}/__init__.py does not say what the package holds"


def test_viser_free_gui_modules_do_not_import_viser():
    bad = check_viser_free(ROOT)
    assert not bad, "these GUI modules must work without viser:\n" + "\n".join(bad)


def test_gui_panels_do_not_import_the_session():
    bad = check_panels(ROOT)
    assert not bad, "the GUI's panels must not import app.gui.session:\n" + "\n".join(bad)


# ---------------------------------------------------------------- the checks can fail


def write(root: Path, rel: str, text: str) -> None:
    p = root / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text, encoding="utf-8")


def test_checks_find_bad_imports(tmp_path):
    write(tmp_path, "core/__init__.py", "from . import graph\n")
    write(tmp_path, "core/graph.py", '"""ok"""\nimport numpy as np\nfrom .model import x\n\n\ndef f():\n'
                                     "    import viser.transforms\n    from app.gui import session\n")
    write(tmp_path, "core/sub/__init__.py", "from .. import graph\nfrom ... import app\n")
    write(tmp_path, "core/bad.py", "from ..app import cli\nimport app\n")
    write(tmp_path, "core/sweepy.py", "import numpy\nfrom distributed import Client\nimport pandas as pd\n"
                                      "import pyarrow.parquet\nimport dask.array\n")
    write(tmp_path, "app/gui/__init__.py", "import viser\n")
    write(tmp_path, "app/gui/live.py", "from viser import ViserServer\n")
    write(tmp_path, "app/gui/predictor.py", "import numpy\n")
    write(tmp_path, "app/gui/plots.py", '"""Plot data (no viser here)."""\nimport viser as vs\n')
    write(tmp_path, "app/gui/panels/__init__.py", "from .. import session\n")
    write(tmp_path, "app/gui/panels/graph.py", "from ..session import Session\nfrom .widgets import w\n")
    write(tmp_path, "app/gui/panels/tabs.py", "import app.gui.session as s\nfrom app.gui.sessions import x\n")

    core = check_core(tmp_path)
    assert [b.split("  (")[0] for b in core] == [
        "core/bad.py:1: from ..app import cli", "core/bad.py:2: import app",
        "core/graph.py:7: import viser.transforms", "core/graph.py:8: from app.gui import session",
        "core/sub/__init__.py:2: from ... import app", "core/sweepy.py:2: from distributed import Client",
        "core/sweepy.py:3: import pandas", "core/sweepy.py:4: import pyarrow.parquet",
        "core/sweepy.py:5: import dask.array"], core
    viser = check_viser_free(tmp_path)
    assert [b.split("  (")[0] for b in viser] == [
        "app/gui/live.py:1: from viser import ViserServer", "app/gui/plots.py:2: import viser"], viser
    panels = check_panels(tmp_path)
    assert [b.split("  (")[0] for b in panels] == [
        "app/gui/panels/__init__.py:1: from .. import session",
        "app/gui/panels/graph.py:1: from ..session import Session",
        "app/gui/panels/tabs.py:1: import app.gui.session"], panels


def test_loose_modules_are_counted(tmp_path):
    for name in ("__init__.py", "paths.py", "cli.py", "bench.py"):
        write(tmp_path, f"app/{name}", "")
    write(tmp_path, "app/gui/__init__.py", "")
    assert loose_app_modules(tmp_path) == ["bench.py", "cli.py", "paths.py"]


def test_panels_module_relative_session_import(tmp_path):
    """app/gui/panels.py as a single module: '.session' is app.gui.session."""
    write(tmp_path, "app/gui/panels.py", "from .session import Session\n")
    assert [b.split("  (")[0] for b in check_panels(tmp_path)] == ["app/gui/panels.py:1: from .session import Session"]
