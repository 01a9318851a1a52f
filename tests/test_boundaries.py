"""The three packages meet only on the wire: check their imports. scamp_cli, the console
scripts' shared helpers, is below all three: the codec itself does not use it."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = {
    "protocol": {"station", "firmware_sim"},
    "firmware_sim": {"station"},
    "station": {"firmware_sim"},
    "scamp_cli": {"station", "firmware_sim"},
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


def test_codec_modules_do_no_io() -> None:
    io_modules = {"serial", "socket", "os", "asyncio", "select", "subprocess"}
    for name in ("crc", "errors", "framing", "messages", "sequence", "vehicle"):
        assert not _imports(ROOT / "protocol" / f"{name}.py") & io_modules, name


def test_the_codec_holds_no_cli_helpers() -> None:
    """protocol is the codec, the spec's facts and the conformance suite: only the suite (its
    console script and its serial link) uses the shared CLI helpers, and no module of
    protocol holds any (argparse)."""
    users = {
        str(f.relative_to(ROOT))
        for f in (ROOT / "protocol").rglob("*.py")
        if "scamp_cli" in _imports(f) or "argparse" in _imports(f)
    }
    assert users <= {"protocol/conformance/cli.py", "protocol/conformance/link.py"}, users
    assert not (ROOT / "protocol" / "cli_support.py").exists()
