"""The bundled sessions and campaigns: package data, read with importlib.resources, so that
`scamp-station run park` works from any directory after `pip install .` or from a wheel."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .config import SessionError

_BUNDLED = resources.files("station") / "bundled"


def _folder(kind: str) -> Path:
    # an installed package (a wheel unpacked in site-packages, or a checkout) is on disk
    return Path(str(_BUNDLED / kind))


def bundled(kind: str = "sessions") -> dict[str, Path]:
    """Name -> file of each bundled session (or campaign, with kind="campaigns")."""
    return {f.stem: f for f in sorted(_folder(kind).glob("*.toml"))}


def resolve(name: str, kind: str = "sessions") -> Path:
    """A file path as given, or a bundled session's (campaign's) name."""
    path = Path(name)
    if path.is_file():
        return path
    found = bundled(kind).get(name.removesuffix(".toml"))
    if found is not None:
        return found
    what = kind.removesuffix("s")
    raise SessionError(
        f"{name}: no such {what} file (bundled ones: {', '.join(bundled(kind)) or 'none'})"
    )


def description(path: Path) -> str:
    """The file's description key, without reading the rest."""
    import tomllib

    try:
        value = tomllib.loads(path.read_text()).get("description", "")
    except (OSError, tomllib.TOMLDecodeError):
        return ""
    return value if isinstance(value, str) else ""
