"""No import circles (issue 24): no module of core/ or app/gui/ imports one that imports it back, directly or
around a loop. Every import counts (also one inside a function) except one under TYPE_CHECKING, which is for
an annotation only. The graph is grimp's (import-linter's), read from the source."""
from __future__ import annotations

import grimp

PACKAGES = ("core", "app.gui")


def circles(adj: dict[str, list[str]]) -> list[list[str]]:
    """The import circles of a graph (module -> modules it imports): its strongly connected components of
    more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in adj.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(adj):
        if v not in index:
            visit(v)
    return out


def test_circles_finds_loops_and_only_loops():
    adj = {"a": ["b"], "b": ["c"], "c": ["a", "d"], "d": ["e"], "e": ["d"], "f": ["a"], "g": []}
    assert sorted(circles(adj)) == [["a", "b", "c"], ["d", "e"]]
    assert circles({"a": ["b"], "b": ["c"], "c": []}) == []


def _graph(exclude_type_checking: bool) -> dict[str, list[str]]:
    g = grimp.build_graph("core", "app", exclude_type_checking_imports=exclude_type_checking, cache_dir=None)
    mods = [m for m in g.modules if any(m == p or m.startswith(p + ".") for p in PACKAGES)]
    return {m: sorted(x for x in g.find_modules_directly_imported_by(m) if x in mods) for m in mods}


def test_no_import_circles_in_the_engine_and_the_gui():
    assert circles(_graph(exclude_type_checking=True)) == []


def test_imports_inside_functions_count():
    """The graph has the lazy imports (core.metrics imports core.timeline inside summarize; app.gui.launch
    imports app.gui.processes inside serve), so a circle through one would be found."""
    adj = _graph(exclude_type_checking=True)
    assert "core.timeline" in adj["core.metrics"]
    assert "app.gui.processes" in adj["app.gui.launch"]
