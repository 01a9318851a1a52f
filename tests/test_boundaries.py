"""The packages meet only on the wire: check their imports. protocol, the codec, imports
nothing of ours; scamp_cli, the console scripts' shared helpers, is above it and below the
rest; conformance checks any vehicle through protocol alone."""

import ast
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


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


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
