"""The layers of pcassoc import one way: read from the source with ``ast``, nothing imported.

Every ``import`` and ``from … import`` of every module counts, at module level, inside
functions and under ``if TYPE_CHECKING:`` alike (a type-only import is still a dependency
of the layer); relative imports are resolved against the importing module's package.
Each subpackage of pcassoc (``pcassoc.io``, ``pcassoc.sar`` with ``sar.products`` and
``sar.corrections``, …) is one node of the graph, each top-level module (``pcassoc.cli``,
``pcassoc.errors``, …) one of its own, and the package's ``__init__`` the node ``pcassoc``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "pcassoc"

#: what ``pcassoc.io`` must not import: it parses files into pcassoc's types and nothing
#: else (it uses pcassoc.types, .constants, .errors, .geodesy, and the process and numba
#: set-up of pcassoc.parallel and pcassoc._numba)
IO_FORBIDDEN = ("pcassoc.sar", "pcassoc.facets", "pcassoc.association", "pcassoc.export",
                "pcassoc.plot")

#: what ``pcassoc.formats`` may import: it reads and writes file formats (PLY, CSV, GeoJSON)
#: for io, export and plot alike, so it sits below them all, beside the errors and constants
FORMATS_ALLOWED = ("pcassoc.errors", "pcassoc.constants")

#: cycles between nodes left in the graph, each the set of nodes of one strongly connected
#: component, with a comment saying why it is there; none is left
KNOWN_CYCLES: tuple[frozenset[str], ...] = ()


class Import(NamedTuple):
    """One import statement: the importing module, its line, and the module imported."""

    source: str
    line: int
    target: str


def module_name(path: Path) -> str:
    """``pcassoc.sar.products.envisat`` for ``pcassoc/sar/products/envisat.py``; a
    package's ``__init__.py`` is the package."""
    parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_modules() -> dict[str, Path]:
    """Every module of pcassoc by its dotted name."""
    return {module_name(path): path for path in sorted(PACKAGE_DIR.rglob("*.py"))
            if "__pycache__" not in path.parts}


def resolve(importer: str, is_package: bool, level: int, module: str | None) -> str:
    """The absolute module a ``from`` import names (``level`` dots before ``module``)."""
    if level == 0:
        return module or ""
    parts = importer.split(".")
    base = parts if is_package else parts[:-1]
    if level > 1:
        base = base[:len(base) - (level - 1)]
    return ".".join([*base, *([module] if module else [])])


def imports(modules: dict[str, Path]) -> Iterator[Import]:
    """Every import of a pcassoc module by a pcassoc module; ``from package import name``
    counts as an import of ``package.name`` when that is a module."""
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = resolve(name, is_package, node.level, node.module)
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules
                           else base for alias in node.names]
            else:
                continue
            for target in dict.fromkeys(targets):
                if target == "pcassoc" or target.startswith("pcassoc."):
                    yield Import(name, node.lineno, target)


def node_of(module: str) -> str:
    """The graph node of a module: its subpackage of pcassoc, else the module itself."""
    return ".".join(module.split(".")[:2])


def edges() -> dict[tuple[str, str], list[Import]]:
    """(node, node it imports) → the imports that make that edge, between distinct nodes."""
    out: dict[tuple[str, str], list[Import]] = {}
    for item in imports(package_modules()):
        key = (node_of(item.source), node_of(item.target))
        if key[0] != key[1]:
            out.setdefault(key, []).append(item)
    return out


def strongly_connected(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[frozenset[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(frozenset(component))
    return found


def _where(found: list[Import]) -> str:
    return ", ".join(f"{item.source}:{item.line} → {item.target}" for item in found[:3])


def test_the_graph_sees_the_layers():
    nodes = {node for pair in edges() for node in pair}
    assert {"pcassoc.io", "pcassoc.sar", "pcassoc.facets", "pcassoc.association",
            "pcassoc.types", "pcassoc.geodesy", "pcassoc.errors", "pcassoc.formats"} <= nodes
    assert resolve("pcassoc.sar.products.envisat", False, 2, "orbit") == "pcassoc.sar.orbit"
    assert resolve("pcassoc.io", True, 1, "lidar") == "pcassoc.io.lidar"
    assert node_of("pcassoc.sar.corrections.tide") == "pcassoc.sar"
    assert node_of("pcassoc.cli") == "pcassoc.cli"


def test_io_imports_no_modelling_layer():
    bad = {pair: found for pair, found in edges().items()
           if pair[0] == "pcassoc.io" and pair[1] in IO_FORBIDDEN}
    assert not bad, "pcassoc.io imports a layer above it:\n" + "\n".join(
        f"  {a} → {b}: {_where(found)}" for (a, b), found in sorted(bad.items()))


def test_formats_is_a_low_layer():
    bad = {pair: found for pair, found in edges().items()
           if pair[0] == "pcassoc.formats" and pair[1] not in FORMATS_ALLOWED}
    assert not bad, "pcassoc.formats imports more than the errors and constants:\n" + \
        "\n".join(f"  {a} → {b}: {_where(found)}" for (a, b), found in sorted(bad.items()))
    users = {a for a, b in edges() if b == "pcassoc.formats"}
    assert {"pcassoc.io", "pcassoc.export", "pcassoc.plot"} <= users


def test_no_cycles_between_subpackages():
    graph: dict[str, set[str]] = {}
    links = edges()
    for a, b in links:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    cycles = [c for c in strongly_connected(graph) if c not in KNOWN_CYCLES]
    lines = []
    for component in cycles:
        lines.append("  cycle " + " ⇄ ".join(sorted(component)))
        for (a, b), found in sorted(links.items()):
            if a in component and b in component:
                lines.append(f"    {a} → {b}: {_where(found)}")
    assert not cycles, "import cycles between subpackages:\n" + "\n".join(lines)


def test_known_cycles_are_still_cycles():
    graph: dict[str, set[str]] = {}
    for a, b in edges():
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    stale = [c for c in KNOWN_CYCLES if c not in strongly_connected(graph)]
    assert not stale, f"KNOWN_CYCLES lists cycles that are gone: {stale}"
