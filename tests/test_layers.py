"""Layers: kneeopt's packages call downward only, read from the source with ``ast``.

Every ``import`` and ``from ... import`` counts, at module level and inside functions, relative
and absolute. A package is the first name under ``kneeopt`` (``kneeopt.model``; a top-level
module such as ``kneeopt.motion`` is its own package; ``kneeopt`` itself is the root's
``__init__``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import kneeopt

ROOT = Path(kneeopt.__file__).resolve().parent


def _module_name(path: Path) -> tuple[str, bool]:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    is_package = parts[-1] == "__init__"
    if is_package:
        parts = parts[:-1]
    return ".".join(parts), is_package


MODULES = {_module_name(p)[0]: p for p in sorted(ROOT.rglob("*.py"))}


def imports_of(path: Path) -> set[str]:
    """The kneeopt modules a file imports (anywhere in it), resolved to names in :data:`MODULES`."""
    name, is_package = _module_name(path)
    package = name.split(".") if is_package else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            # ``from kneeopt.x import y``: y is a submodule or a name of kneeopt.x
            targets = [f"{module}.{a.name}" if f"{module}.{a.name}" in MODULES else module for a in node.names]
        else:
            continue
        for t in targets:
            if t != "kneeopt" and not t.startswith("kneeopt."):
                continue
            while t not in MODULES:  # ``import kneeopt.a.b.c`` where c is a name: its module
                t = t.rsplit(".", 1)[0]
            found.add(t)
    return found


def package_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "kneeopt"


def package_graph() -> dict[str, dict[str, list[str]]]:
    """``{package: {imported package: [the 'module -> module' imports that make the edge]}}``."""
    graph: dict[str, dict[str, list[str]]] = {}
    for module, path in MODULES.items():
        graph.setdefault(package_of(module), {})
        for target in sorted(imports_of(path)):
            a, b = package_of(module), package_of(target)
            if a != b:
                graph[a].setdefault(b, []).append(f"{module} -> {target}")
    return graph


def cycles(graph) -> list[list[str]]:
    """The strongly connected components of more than one package (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, {}):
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def describe(graph, comp) -> str:
    lines = []
    for a in comp:
        for b in comp:
            for edge in graph[a].get(b, []):
                lines.append(f"  {a} -> {b}: {edge}")
    return "\n".join(lines)


def test_the_reader_sees_function_level_and_relative_imports(tmp_path):
    # motion.py writes through kneeopt.files inside a method (a function-level relative import)
    assert "kneeopt.files" in imports_of(MODULES["kneeopt.motion"])
    # the root package's __init__ reaches the API with ``from .api import ...``
    assert "kneeopt.api" in imports_of(MODULES["kneeopt"])
    # and the graph finds a planted cycle
    graph = {"a": {"b": ["a.x -> b.y"]}, "b": {"c": ["b.y -> c.z"]}, "c": {"a": ["c.z -> a.x"]}, "d": {"a": []}}
    assert cycles(graph) == [["a", "b", "c"]]


def test_no_import_cycle_between_packages():
    graph = package_graph()
    found = cycles(graph)
    assert not found, "import cycles between kneeopt's packages:\n" + "\n".join(describe(graph, c) for c in found)


def test_geometry_imports_nothing_of_kneeopt_but_errors():
    bad = {m: sorted(t for t in imports_of(p) if not t.startswith("kneeopt.geometry") and t != "kneeopt.errors")
           for m, p in MODULES.items() if m.startswith("kneeopt.geometry")}
    assert {m: t for m, t in bad.items() if t} == {}
    assert "kneeopt.geometry.anatomy" in MODULES and "kneeopt.geometry.symbolic" in MODULES


@pytest.mark.parametrize("bottom", ["kneeopt.errors", "kneeopt.units", "kneeopt.files", "kneeopt.version"])
def test_bottom_modules_import_only_errors_and_version(bottom):
    assert imports_of(MODULES[bottom]) <= {"kneeopt.errors", "kneeopt.version"}


def _third_party(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_nothing_below_the_views_imports_matplotlib_or_meshcat():
    # the views, and the commands and API above them, may; nothing else
    above = ("kneeopt.viz", "kneeopt.commands", "kneeopt.api", "kneeopt.cli", "kneeopt.__main__")
    offenders = {m: sorted(_third_party(p) & {"matplotlib", "meshcat"}) for m, p in MODULES.items()
                 if not m.startswith(above)}
    assert {m: v for m, v in offenders.items() if v} == {}
    assert "matplotlib" in _third_party(MODULES["kneeopt.viz.figures"])  # the check sees what it looks for
