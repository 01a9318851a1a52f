"""The packages meet only on the wire: check their imports. protocol, the codec, imports
nothing of ours; scamp_cli, the console scripts' shared helpers, is above it and below the
rest; conformance checks any vehicle through protocol alone."""

import ast
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = {
    "protocol": {"station", "firmware_sim", "scamp_cli", "conformance"},
    "conformance": {"station", "firmware_sim"},
    "firmware_sim": {"station", "conformance"},
    "station": {"firmware_sim"},
    "scamp_cli": {"station", "firmware_sim", "conformance"},
}


def _draw_rooms():
    spec = importlib.util.spec_from_file_location("draw_rooms", ROOT / "tools" / "draw_rooms.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ROOMS = _draw_rooms()  # the drawing's own reading of the imports, which these checks share


def _imports(path: Path) -> set[str]:
    """The top-level names a module imports (a relative import names its own package)."""
    package = ".".join(path.parent.relative_to(ROOT).parts)
    return {name.split(".")[0] for name in ROOMS._imported(path, package) if name}


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_stay_inside_their_boundary(package: str) -> None:
    offenders = {
        str(f.relative_to(ROOT)): sorted(_imports(f) & FORBIDDEN[package])
        for f in (ROOT / package).rglob("*.py")
        if _imports(f) & FORBIDDEN[package]
    }
    assert not offenders


def test_the_codec_does_no_io_and_holds_no_cli() -> None:
    """Bytes in, events out: no module of protocol opens, reads or writes anything, nor
    parses a command line (the conformance suite, which does, is a package of its own)."""
    io_modules = {"serial", "socket", "os", "asyncio", "select", "subprocess", "argparse"}
    for path in (ROOT / "protocol").rglob("*.py"):
        assert not _imports(path) & io_modules, path.name
    assert not (ROOT / "protocol" / "conformance").exists()


def test_no_room_imports_a_room_that_imports_it_back() -> None:
    """Each package folder is a room; the rooms' imports run one way (docs/architecture.md)."""
    rooms = ROOMS
    graph = rooms.room_graph()
    assert {"station.commands", "station.session", "station.identify"} <= set(graph)
    assert rooms.cycles(graph) == []


def test_the_architecture_page_draws_todays_imports() -> None:
    """docs/architecture.md's drawing is what tools/draw_rooms.py draws of the code now."""
    rooms = ROOMS
    page = (ROOT / "docs" / "architecture.md").read_text()
    drawn = page.split("```mermaid\n", 1)[1].split("```", 1)[0].strip()
    assert drawn == rooms.mermaid(rooms.room_graph()), "run: python3 tools/draw_rooms.py"


def test_the_commands_are_one_room() -> None:
    """What scamp-station runs by name lives in station/commands; station's top holds only
    its package files."""
    top = sorted(f.name for f in (ROOT / "station").glob("*.py"))
    assert top == ["__init__.py", "__main__.py"]


def _untyped_contracts(path: Path) -> list[str]:
    """Where a module of station's types a contract as `dict[str, Any]`: a dataclass's field,
    or the parameters and return of a public function or method."""
    tree = ast.parse(path.read_text())

    def untyped(annotation: ast.expr | None) -> bool:
        return annotation is not None and "dict[str, Any]" in ast.unparse(annotation)

    found: list[str] = []

    def visit(body: list[ast.stmt], owner: str, in_dataclass: bool) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef):
                dataclass = any("dataclass" in ast.unparse(d) for d in node.decorator_list)
                if not node.name.startswith("_"):
                    visit(node.body, f"{owner}{node.name}.", dataclass)
            elif isinstance(node, ast.AnnAssign) and in_dataclass and untyped(node.annotation):
                found.append(f"{path}: {owner}{ast.unparse(node.target)}")
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                if node.name.startswith("_") and node.name != "__init__":
                    continue
                args = node.args
                every = [*args.posonlyargs, *args.args, *args.kwonlyargs]
                every += [a for a in (args.vararg, args.kwarg) if a is not None]
                if untyped(node.returns) or any(untyped(a.annotation) for a in every):
                    found.append(f"{path}: {owner}{node.name}()")

    visit(tree.body, "", False)
    return found


def test_no_dict_of_anything_in_stations_contracts() -> None:
    """Between station's modules a value is a typed record, or a JSON document named as one
    (scamp_cli.json_documents), never `dict[str, Any]`."""
    found = [
        hit for path in sorted((ROOT / "station").rglob("*.py")) for hit in _untyped_contracts(path)
    ]
    assert not found, "\n".join(found)
