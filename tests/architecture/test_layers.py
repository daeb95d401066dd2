"""The package layers import one way and no module imports itself back through others.

Layers, lowest first: ``blocks`` <- ``graphs`` (engine) <- ``library`` <- ``application``
(FREQ_SEPA) <- the facade, CLI, test kit and benchmarks. Every import counts, including the
ones inside functions. Run ``python3 -m pytest tests/architecture -q`` to check.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = {
    "freqsep.blocks": ROOT / "blocks",
    "freqsep.graphs": ROOT / "graphs",
    "freqsep.library": ROOT / "library",
    "freqsep.benchmarks": ROOT / "benchmarks",
    "freqsep": ROOT / "freqsep",
}
LAYER = {
    "freqsep.blocks": 0,
    "freqsep.graphs": 1,
    "freqsep.library": 2,
    "freqsep.application": 3,
}
TOP = 4  # freqsep (facade), freqsep.cli, freqsep.testing, freqsep.benchmarks


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for pkg, folder in FOLDERS.items():
        for f in folder.rglob("*.py"):
            rel = f.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            name = ".".join([pkg, *parts])
            if pkg == "freqsep" and parts and parts[0] in ("blocks", "graphs", "library"):
                continue
            mods[name] = f
    return mods


def _layer(module: str) -> int:
    for prefix, layer in sorted(LAYER.items(), key=lambda kv: -len(kv[0])):
        if module == prefix or module.startswith(prefix + "."):
            return layer
    return TOP


def _top_level(tree: ast.Module):
    """Import statements that run when the module is imported (not in functions, classes or
    ``if TYPE_CHECKING:``)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, ast.If):
            test = ast.unparse(node.test)
            if "TYPE_CHECKING" not in test:
                todo += node.body + node.orelse
        elif isinstance(node, ast.Try):
            todo += node.body + node.orelse + node.finalbody
            for h in node.handlers:
                todo += h.body
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node


def _imports(name: str, path: Path, known: set[str], top_level: bool = False) -> set[str]:
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    found: set[str] = set()
    tree = ast.parse(path.read_text())
    for node in _top_level(tree) if top_level else ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def _graph(top_level: bool = False) -> nx.DiGraph:
    mods = _modules()
    g = nx.DiGraph()
    g.add_nodes_from(mods)
    for name, path in mods.items():
        for dep in _imports(name, path, set(mods), top_level):
            g.add_edge(name, dep)
    return g


def _package(module: str) -> str:
    for prefix in sorted(LAYER, key=len, reverse=True):
        if module == prefix or module.startswith(prefix + "."):
            return prefix
    return module


def test_layers_import_downwards_only():
    g = _graph()
    upward = [
        f"{a} (layer {_layer(a)}) imports {b} (layer {_layer(b)})"
        for a, b in g.edges
        if _layer(b) > _layer(a)
    ]
    assert not upward, "\n".join(upward)


def test_no_import_circles_between_packages():
    """blocks, graphs, library, application and the top level, every import counted."""
    g = nx.DiGraph()
    for a, b in _graph().edges:
        if _package(a) != _package(b):
            g.add_edge(_package(a), _package(b))
    cycles = list(nx.simple_cycles(g))
    assert not cycles, "\n".join(" -> ".join(c + [c[0]]) for c in cycles)


def test_no_import_circles_inside_graphs():
    """The engine's modules import one way, every import counted."""
    g = _graph().subgraph([m for m in _modules() if m.startswith("freqsep.graphs.")])
    cycles = list(nx.simple_cycles(g))
    assert not cycles, "\n".join(" -> ".join(c + [c[0]]) for c in cycles)


def test_no_module_imports_itself_back_at_import_time():
    """No circle of import-time imports anywhere. (Inside a package, a method may import a
    higher module of the same package on call, e.g. ``DiscreteLTI.to_block``.)"""
    g = _graph(top_level=True)
    # a package's __init__ re-exporting its own modules is not a circle of the code
    g.remove_edges_from([(a, b) for a, b in list(g.edges) if a.startswith(b + ".")])
    cycles = list(nx.simple_cycles(g))
    assert not cycles, "\n".join(" -> ".join(c + [c[0]]) for c in cycles)


def test_the_check_sees_the_code():
    g = _graph()
    assert g.has_edge("freqsep.graphs.compiler", "freqsep.graphs.validation")
    assert g.has_edge("freqsep.application.builder", "freqsep.graphs")
    assert g.number_of_nodes() > 40
