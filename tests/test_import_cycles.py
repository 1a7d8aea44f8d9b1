"""No import cycle inside the package, hidden or not.

The import graph of ``bha_advisor`` is read from the source with :mod:`ast`: every
``import``/``from ... import`` anywhere in a module (at module level, inside functions and
methods, under ``if TYPE_CHECKING:``) is an edge. An import inside a function still makes the
two modules depend on each other; it only hides the cycle from the interpreter at start-up.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = "bha_advisor"
ROOT = Path(__file__).resolve().parents[1] / PACKAGE


def modules_of(package_dir: Path) -> dict[str, Path]:
    """{dotted module name: source file} of every module of a package folder."""
    out = {}
    for p in sorted(package_dir.rglob("*.py")):
        parts = p.relative_to(package_dir.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


def _resolve(importer: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module name of a ``from ... import`` (relative ones resolved)."""
    if node.level == 0:
        return node.module or ""
    base = importer.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """{module: the package modules it imports}, from every import statement of its source."""
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps: set[str] = set()
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, is_package, node)
                # ``from pkg import mod`` imports the submodule pkg.mod; ``from mod import x`` mod
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for t in targets:
                while t and t not in modules:  # ``import a.b.c`` of a name inside a module
                    t = t.rpartition(".")[0]
                if t.split(".")[0] == PACKAGE and t != name:
                    deps.add(t)
        graph[name] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (a path that returns to its start) per strongly connected component."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan; the package is small enough for recursion
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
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
                components.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    out = []
    for comp in components:
        members = set(comp)
        start = comp[0]
        # the shortest way back to the start inside the component (breadth first)
        prev: dict[str, str] = {}
        frontier = [start]
        found = None
        while frontier and found is None:
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & members):
                    if w == start:
                        found = v
                        break
                    if w not in prev:
                        prev[w] = v
                        nxt.append(w)
                if found is not None:
                    break
            frontier = nxt
        assert found is not None
        path = [found]
        while path[-1] != start:
            path.append(prev[path[-1]])
        out.append([*reversed(path), start])
    return out


def test_the_graph_sees_function_level_and_relative_imports(tmp_path: Path) -> None:
    pkg = tmp_path / PACKAGE
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("def f():\n    from bha_advisor.sub import b\n")
    (pkg / "sub" / "b.py").write_text("from typing import TYPE_CHECKING\n"
                                      "if TYPE_CHECKING:\n    from . import c\n")
    (pkg / "sub" / "c.py").write_text("import bha_advisor.sub.a.f\n")
    (pkg / "sub" / "d.py").write_text("from .a import f\nimport os\n")
    graph = import_graph(modules_of(pkg))
    assert graph["bha_advisor.sub.a"] == {"bha_advisor.sub.b"}
    assert graph["bha_advisor.sub.b"] == {"bha_advisor.sub.c"}
    assert graph["bha_advisor.sub.c"] == {"bha_advisor.sub.a"}
    assert graph["bha_advisor.sub.d"] == {"bha_advisor.sub.a"}
    assert cycles(graph) == [["bha_advisor.sub.a", "bha_advisor.sub.b", "bha_advisor.sub.c",
                              "bha_advisor.sub.a"]]
    assert cycles({**graph, "bha_advisor.sub.c": set()}) == []


def test_the_package_has_no_import_cycle() -> None:
    modules = modules_of(ROOT)
    assert f"{PACKAGE}.bag.bags" in modules and len(modules) > 50
    found = cycles(import_graph(modules))
    assert not found, "import cycles: " + "; ".join(" -> ".join(c) for c in found)
