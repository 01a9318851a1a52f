"""The rooms of the code and who imports whom, drawn for docs/architecture.md.

A room is a package folder (station's sub-packages each one of their own). Run it to print
the drawing (a Mermaid graph, which GitHub renders); tests/test_boundaries.py checks that
docs/architecture.md holds the drawing of today's code and that no arrow runs up (the rooms'
imports have no cycle).

    python3 tools/draw_rooms.py
"""

from __future__ import annotations

import ast
import sys
from graphlib import TopologicalSorter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("protocol", "conformance", "scamp_cli", "firmware_sim", "station")


def _rooms() -> dict[str, Path]:
    """Room name (dotted) -> its folder: every folder of a package holding .py files."""
    out = {}
    for package in PACKAGES:
        for init in sorted((ROOT / package).rglob("__init__.py")):
            folder = init.parent
            out[".".join(folder.relative_to(ROOT).parts)] = folder
    return out


def _room_of(module: str, rooms: dict[str, Path]) -> str | None:
    """The innermost room a dotted module name lies in."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        name = ".".join(parts[:n])
        if name in rooms:
            return name
    return None


def _imported(path: Path, package: str) -> set[str]:
    """Dotted names a module imports, relative imports resolved against `package`."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            names.add(module)
            names |= {f"{module}.{a.name}" for a in node.names}
    return names


def room_graph() -> dict[str, set[str]]:
    """Room -> the rooms its modules import (itself left out)."""
    rooms = _rooms()
    graph: dict[str, set[str]] = {name: set() for name in rooms}
    for name, folder in rooms.items():
        for path in folder.glob("*.py"):
            for module in _imported(path, name):
                room = _room_of(module, rooms)
                if room is not None and room != name:
                    graph[name].add(room)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Each pair of rooms that import each other, however far round."""
    reach = {a: set(bs) for a, bs in graph.items()}
    changed = True
    while changed:
        changed = False
        for a in reach:
            more = set().union(*(reach[b] for b in reach[a])) - reach[a]
            if more:
                reach[a] |= more
                changed = True
    return sorted((a, b) for a in reach for b in reach[a] if a < b and a in reach[b])


def _node(room: str) -> str:
    return f"{room.replace('.', '_')}[{room}]"


def mermaid(graph: dict[str, set[str]]) -> str:
    """The drawing: rooms top to bottom, each arrow from a room to one it imports; an arrow
    that a longer way down already implies is left out, so that the layers show."""
    order = list(TopologicalSorter(graph).static_order())  # imported rooms first
    below: dict[str, set[str]] = {}
    for room in order:
        below[room] = set(graph[room]).union(*(below[b] for b in graph[room]))
    lines = ["graph TD"]
    for room in reversed(order):
        implied = set().union(*(below[b] for b in graph[room]))
        for target in sorted(graph[room] - implied):
            lines.append(
                f"    {room.replace('.', '_')}[{room}] --> {target.replace('.', '_')}[{target}]"
            )
    return "\n".join(lines)


def main() -> int:
    graph = room_graph()
    found = cycles(graph)
    if found:
        for a, b in found:
            print(f"{a} and {b} import each other", file=sys.stderr)
        return 1
    print(mermaid(graph))
    return 0


if __name__ == "__main__":
    sys.exit(main())
