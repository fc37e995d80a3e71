"""Every import points down: the package's layers as docs/architecture.md draws them, and no circle.

Read from the source alone (ast; nothing is imported): every ``import`` of a ``cpt_predictor`` module, at
module level or inside a function, ``if TYPE_CHECKING:`` included.  A *room* is a subpackage
(``scene``, ``online``, ...) or a top-level module (``training``, ``cli``).  The layer picture is the
first code block under "Layers and modules" in docs/architecture.md, one layer per line, top first;
a room may import its own modules and rooms of lower lines only.  No file may import itself back
through others (a file-level circle), inside a room either.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "cpt_predictor"
ARCHITECTURE = ROOT / "docs" / "architecture.md"


def _modules() -> dict[str, Path]:
    """Dotted module name -> file (a package by its name, not ``.__init__``)."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The package module ``name`` refers to (a name imported from a module resolves to that module)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, path: Path) -> set[str]:
    """The package modules ``module`` imports."""
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            targets = [f"{prefix}.{a.name}" for a in node.names]
        else:
            continue
        for target in targets:
            if target.split(".")[0] == PACKAGE.name:
                resolved = _resolve(target)
                if resolved and resolved != module:
                    out.add(resolved)
    return out


EDGES = {m: _imports(m, p) for m, p in MODULES.items()}


def room(module: str) -> str:
    """The subpackage or top-level module a module belongs to (the package itself: its own room)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def layers() -> list[list[str]]:
    """The layer picture of docs/architecture.md, top layer first."""
    text = ARCHITECTURE.read_text(encoding="utf-8")
    section = text.split("## Layers and modules", 1)[1]
    block = re.search(r"```[^\n]*\n(.*?)```", section, re.S)
    assert block, "docs/architecture.md: no code block with the layer picture under 'Layers and modules'"
    return [line.split() for line in block.group(1).splitlines() if line.strip()]


def test_the_picture_names_every_room_once():
    named = [r for layer in layers() for r in layer]
    rooms = {room(m) for m in MODULES if m != PACKAGE.name}
    assert sorted(named) == sorted(rooms), "docs/architecture.md's layer picture must name every room once"


def test_every_import_points_down():
    level = {r: i for i, layer in enumerate(layers()) for r in layer}
    upward = sorted(f"{a} -> {b} ({room(a)} imports {room(b)}, not below it)"
                    for a, targets in EDGES.items() for b in targets
                    if PACKAGE.name not in (a, b) and room(a) != room(b) and level[room(b)] <= level[room(a)])
    assert not upward, "imports that do not point down:\n" + "\n".join(upward)


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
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


def test_no_file_imports_itself_back():
    circles = _circles(EDGES)
    assert not circles, "file-level import circles:\n" + "\n".join(" <-> ".join(c) for c in circles)


@pytest.mark.parametrize("graph, circle", [({"a": {"b"}, "b": {"c"}, "c": {"a"}}, ["a", "b", "c"]),
                                           ({"a": {"b"}, "b": set()}, None)])
def test_the_circle_finder_finds_circles(graph, circle):
    assert _circles(graph) == ([circle] if circle else [])
