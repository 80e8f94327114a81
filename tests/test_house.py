"""The house rules of core/ and app/ (issue 24), read from the source by AST so they hold from now on:

(a) every module <= 420 lines, every class <= 310, every function or method <= 65 (the guide's 400 / 300 /
    60 with a little slack); numba-jitted functions are exempt (a kernel reads best whole);
(b) no import circles between the modules of core and app (imports under ``if TYPE_CHECKING:`` do not count:
    they never run; imports inside a function do: they run when it is called);
(c) app/ keeps at most 4 loose modules besides __init__.py: everything else lives in a package by job.

Each failure names the file, the unit and its size, or the modules of the circle with the line of each
import."""
from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("core", "app")
MODULE_LINES, CLASS_LINES, FUNCTION_LINES = 420, 310, 65
LOOSE_APP_MODULES = 4
JIT_NAMES = {"njit", "jit", "vectorize", "guvectorize", "cfunc", "stencil"}


def sources(root: Path, packages=PACKAGES) -> list[Path]:
    """Every .py file under the packages, sorted."""
    return sorted(p for pkg in packages for p in (root / pkg).rglob("*.py") if "__pycache__" not in p.parts)


def module_name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


# ---------------------------------------------------------------------------------------------- (a) sizes

def _callee_name(node: ast.expr) -> str | None:
    """'njit' for njit, numba.njit, njit(...), numba.njit(cache=True): the name being called or applied."""
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Name):
        return node.id
    return None


def jitted_names(tree: ast.Module) -> set[str]:
    """Functions compiled by numba: decorated (@njit, @numba.njit(...)) or wrapped (f = numba.njit(...)(_f))."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if any(_callee_name(d) in JIT_NAMES for d in node.decorator_list):
                out.add(node.name)
        elif isinstance(node, ast.Call) and _callee_name(node.func) in JIT_NAMES:
            out.update(a.id for a in node.args if isinstance(a, ast.Name))
    return out


def size_violations(root: Path, path: Path) -> list[str]:
    """'file: unit: N lines (limit L)' for the module, each class and each function over its limit."""
    text = path.read_text(encoding="utf-8")
    tree = ast.parse(text, filename=str(path))
    rel = path.relative_to(root).as_posix()
    out = []
    n = len(text.splitlines())
    if n > MODULE_LINES:
        out.append(f"{rel}: module: {n} lines (limit {MODULE_LINES})")
    jitted = jitted_names(tree)

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                name = f"{prefix}{child.name}"
                size = child.end_lineno - child.lineno + 1
                if isinstance(child, ast.ClassDef):
                    if size > CLASS_LINES:
                        out.append(f"{rel}:{child.lineno}: class {name}: {size} lines (limit {CLASS_LINES})")
                elif size > FUNCTION_LINES and child.name not in jitted:
                    out.append(f"{rel}:{child.lineno}: function {name}: {size} lines (limit {FUNCTION_LINES})")
                visit(child, f"{name}.")
            else:
                visit(child, prefix)

    visit(tree, "")
    return out


# --------------------------------------------------------------------------------------------- (b) circles

@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    file: str
    line: int


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST):
    """Every Import / ImportFrom node that runs, i.e. outside the body of an ``if TYPE_CHECKING:``."""
    for child in ast.iter_child_nodes(tree):
        if isinstance(child, ast.If) and _is_type_checking(child.test):
            for node in child.orelse:
                yield from _imports_in(node)
            continue
        yield from _imports_in(child)


def _imports_in(node: ast.AST):
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        yield node
    else:
        yield from _imports(node)


def import_graph(root: Path, packages=PACKAGES) -> tuple[set[str], list[Edge]]:
    """The modules of the packages and every import edge between two of them (the most specific module a
    statement names: ``from app.gui import look`` is an edge to app.gui.look, ``from core import simulate``
    to core.simulate if that is a module, else to the package core)."""
    paths = sources(root, packages)
    modules = {module_name(root, p): p for p in paths}

    def known(name: str) -> str | None:
        while name:
            if name in modules:
                return name
            name = name.rpartition(".")[0]
        return None

    edges = []
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        rel = path.relative_to(root).as_posix()
        for node in _imports(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [known(alias.name) for alias in node.names]
            else:
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")
                    anchor = anchor[: len(anchor) - (node.level - 1)]
                    base = ".".join([*anchor, *([base] if base else [])])
                for alias in node.names:
                    full = f"{base}.{alias.name}" if base else alias.name
                    targets.append(full if full in modules else known(base))
            for target in targets:
                if target and target != name:
                    edges.append(Edge(name, target, rel, node.lineno))
    return set(modules), edges


def strongly_connected(nodes: set[str], edges: list[Edge]) -> list[list[str]]:
    """Tarjan's components with more than one module (each is a knot of import circles), sorted."""
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for e in edges:
        succ[e.source].append(e.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in succ[v]:
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(nodes):
        if v not in index:
            connect(v)
    return sorted(out)


def shortest_cycle(start: str, members: list[str], edges: list[Edge]) -> list[Edge]:
    """The shortest import circle from start back to start inside one component (breadth first)."""
    inside = set(members)
    succ: dict[str, list[Edge]] = {}
    for e in edges:
        if e.source in inside and e.target in inside:
            succ.setdefault(e.source, []).append(e)
    came: dict[str, Edge] = {}
    frontier = [start]
    while frontier:
        following = []
        for v in frontier:
            for e in succ.get(v, []):
                if e.target == start:
                    path = [e]
                    while path[0].source != start:
                        path.insert(0, came[path[0].source])
                    return path
                if e.target not in came:
                    came[e.target] = e
                    following.append(e.target)
        frontier = following
    raise AssertionError(f"{start} is in no circle of {members}")


def circles(root: Path, packages=PACKAGES) -> list[str]:
    """One line per knot of circles: its modules and its shortest circle with the line of each import."""
    nodes, edges = import_graph(root, packages)
    out = []
    for comp in strongly_connected(nodes, edges):
        cycle = shortest_cycle(comp[0], comp, edges)
        route = " -> ".join([cycle[0].source, *(e.target for e in cycle)])
        where = ", ".join(f"{e.file}:{e.line}" for e in cycle)
        out.append(f"circle {route} (imports at {where}); its knot: {', '.join(comp)}")
    return out


def loose_app_modules(root: Path) -> list[str]:
    return sorted(p.name for p in (root / "app").glob("*.py") if p.name != "__init__.py")


# ------------------------------------------------------------------------------------------------ the tests

def test_every_module_class_and_function_is_within_its_size():
    problems = [v for path in sources(ROOT) for v in size_violations(ROOT, path)]
    assert not problems, f"{len(problems)} units over size:\n" + "\n".join(problems)


def test_no_import_circles_between_modules():
    found = circles(ROOT)
    assert not found, f"{len(found)} import circles:\n" + "\n".join(found)


def test_app_keeps_at_most_four_loose_modules():
    loose = loose_app_modules(ROOT)
    assert len(loose) <= LOOSE_APP_MODULES, (
        f"app/ has {len(loose)} loose modules besides __init__.py (limit {LOOSE_APP_MODULES}): {', '.join(loose)}")


# ---------------------------------------------------------------------- the checkers, on a hand-made tree

def _write(root: Path, name: str, text: str) -> None:
    path = root / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


def _function(name: str, body_lines: int, indent: str = "", decorator: str = "") -> str:
    head = f"{indent}{decorator}\n" if decorator else ""
    return head + f"{indent}def {name}():\n" + "".join(f"{indent}    x = {i}\n" for i in range(body_lines - 1))


def test_size_checker_names_file_unit_and_size_and_exempts_kernels(tmp_path):
    source = (
        "import numba\n"
        + _function("short", FUNCTION_LINES)                       # exactly at the limit: fine
        + _function("too_long", FUNCTION_LINES + 1)
        + _function("kernel", 200, decorator="@numba.njit(cache=True)")
        + _function("_wrapped", 200)
        + "wrapped = numba.njit(cache=True)(_wrapped)\n"
        + "class Big:\n" + _function("method", FUNCTION_LINES + 5, indent="    ")
        + "".join(_function(f"m{i}", 60, indent="    ") for i in range(5))
    )
    _write(tmp_path, "core/mod.py", source)
    problems = size_violations(tmp_path, tmp_path / "core/mod.py")
    lines = len(source.splitlines())
    big = FUNCTION_LINES + 5 + 5 * 60 + 1
    assert problems == [
        f"core/mod.py: module: {lines} lines (limit {MODULE_LINES})",
        f"core/mod.py:{2 + FUNCTION_LINES}: function too_long: {FUNCTION_LINES + 1} lines (limit {FUNCTION_LINES})",
        f"core/mod.py:{lines - big + 1}: class Big: {big} lines (limit {CLASS_LINES})",
        f"core/mod.py:{lines - big + 2}: function Big.method: {FUNCTION_LINES + 5} lines (limit {FUNCTION_LINES})",
    ]


def test_circle_finder_reports_the_route_and_skips_type_checking(tmp_path):
    _write(tmp_path, "core/__init__.py", "")
    _write(tmp_path, "core/a.py", "from core import b\n")
    _write(tmp_path, "core/b.py", "import math\n\n\ndef f():\n    from .c import g\n    return g\n")
    _write(tmp_path, "core/c.py", "from core.a import x\n")                       # a -> b -> c -> a
    _write(tmp_path, "core/d.py", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from core import e\n")
    _write(tmp_path, "core/e.py", "from . import d\n")                            # only e -> d runs
    _write(tmp_path, "app/__init__.py", "")
    _write(tmp_path, "app/x.py", "import core.a\n")
    found = circles(tmp_path)
    assert found == ["circle core.a -> core.b -> core.c -> core.a (imports at core/a.py:1, core/b.py:5, "
                     "core/c.py:1); its knot: core.a, core.b, core.c"]
    _write(tmp_path, "core/d.py", "from core import e\n")                         # now d <-> e runs
    assert len(circles(tmp_path)) == 2
    assert "circle core.d -> core.e -> core.d" in circles(tmp_path)[1]


def test_loose_module_count_reads_app_top_level_only(tmp_path):
    for name in ("__init__.py", "paths.py", "one.py", "gui/__init__.py", "gui/scene.py"):
        _write(tmp_path, f"app/{name}", "")
    assert loose_app_modules(tmp_path) == ["one.py", "paths.py"]
