# SPDX-License-Identifier: Apache-2.0
"""The package layout: no import cycles between damperlab modules, no private cross-module calls.

The module graph is computed from the source itself with :mod:`ast`: every ``import`` and
``from ... import`` of a damperlab module, at module level or inside a function, is an edge.
Expected values are invariants of that graph (it is acyclic; no edge names another module's
underscore name), nothing is listed by hand.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PKG = SRC / "damperlab"


def _module_name(path: Path) -> str:
    """Dotted name of a source file: src/damperlab/io/measured.py -> damperlab.io.measured."""
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PKG.rglob("*.py"))}


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _absolute(current: str, level: int, module: str | None) -> str:
    """Resolve ``from <level dots><module> import`` written in module *current*."""
    if level == 0:
        return module or ""
    base = current.split(".")
    if not _is_package(current):
        base = base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _known(name: str) -> str | None:
    """The damperlab module *name* refers to, or None when it is outside the package."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _edges(name: str, tree: ast.AST):
    """(target module, imported name or None, line) for every damperlab import in *tree*."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = _known(alias.name)
                if target:
                    yield target, None, node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(name, node.level, node.module)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in MODULES:  # from . import shimstack: a module
                    yield sub, None, node.lineno
                else:
                    target = _known(base)
                    if target:
                        yield target, alias.name, node.lineno


def _graph():
    """Module -> {imported module: first line}, and the per-module alias -> module maps."""
    graph, aliases, trees = {}, {}, {}
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        trees[name] = tree
        graph[name] = {}
        aliases[name] = {}
        for target, _imported, line in _edges(name, tree):
            if target != name:
                graph[name].setdefault(target, line)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                base = _absolute(name, node.level, node.module)
                for a in node.names:
                    if f"{base}.{a.name}" in MODULES:
                        aliases[name][a.asname or a.name] = f"{base}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.asname and a.name in MODULES:
                        aliases[name][a.asname] = a.name
    return graph, aliases, trees


GRAPH, ALIASES, TREES = _graph()


def _package_of(name: str) -> str:
    return name if _is_package(name) else name.rpartition(".")[0]


def _cycle_edges(graph):
    """Edges that count for cycles. A package's ``__init__`` re-exporting its own submodules
    (damperlab.shimstack -> damperlab.shimstack.contact) is how a subpackage presents its API,
    and a submodule importing its parent package means importing that API: both directions
    would make every subpackage a trivial cycle, so imports of one's own package's
    ``__init__`` are resolved to nothing and re-exports stay as edges."""
    out = {}
    for a, targets in graph.items():
        out[a] = {b: line for b, line in targets.items() if not (_is_package(b) and a.startswith(b + "."))}
    return out


def _find_cycle(graph):
    """One import cycle as a list of modules (first == last), or None."""
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(graph, WHITE)
    stack = []

    def visit(n):
        colour[n] = GREY
        stack.append(n)
        for m in sorted(graph[n]):
            if colour[m] == GREY:
                return stack[stack.index(m) :] + [m]
            if colour[m] == WHITE:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        colour[n] = BLACK
        return None

    for n in sorted(graph):
        if colour[n] == WHITE:
            found = visit(n)
            if found:
                return found
    return None


def test_graph_sees_the_package():
    # The walk found the flat core and the subpackages, and the edges that certainly exist.
    assert "damperlab.model" in MODULES and "damperlab.shimstack" in MODULES
    assert "damperlab.shimstack" in GRAPH["damperlab.model"]
    assert "damperlab.errors" in GRAPH["damperlab.definition"]


def test_cycle_finder_reports_a_cycle():
    # The finder itself on a graph with a known cycle b -> c -> d -> b.
    g = {"a": {"b": 1}, "b": {"c": 1}, "c": {"d": 1}, "d": {"b": 1}}
    assert _find_cycle(g) == ["b", "c", "d", "b"]
    assert _find_cycle({"a": {"b": 1}, "b": {}}) is None


def test_no_import_cycles():
    graph = _cycle_edges(GRAPH)
    cycle = _find_cycle(graph)
    if cycle:
        hops = [f"{a} (line {graph[a][b]}) -> {b}" for a, b in zip(cycle, cycle[1:])]
        pytest.fail("import cycle: " + "; ".join(hops))


def _private_uses():
    """'module:line: what' for every use of another damperlab module's underscore name."""
    bad = []
    for name, tree in TREES.items():
        for target, imported, line in _edges(name, tree):
            if target != name and imported and imported.startswith("_") and f"{target}.{imported}" not in MODULES:
                bad.append(f"{name}:{line}: imports {target}.{imported}")
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
                and isinstance(node.value, ast.Name)
            ):
                target = ALIASES[name].get(node.value.id)
                if target and target != name and f"{target}.{node.attr}" not in MODULES:
                    bad.append(f"{name}:{node.lineno}: uses {target}.{node.attr}")
    return bad


def test_no_private_cross_module_names():
    assert _private_uses() == []
