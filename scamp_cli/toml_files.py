"""A TOML file read with one line for each way it can be wrong (unreadable, not text, not
TOML), the same line whichever package reads it: a vehicle profile, a body's response."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def read_toml(path: Path, kind: str, error: type[Exception]) -> dict[str, Any]:
    """The file's tables; else `error` with the one line that says what is wrong (`kind`,
    what the file should be: "a profile")."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise error(f"cannot read {path}: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: is not a text file ({kind} is TOML)") from None
    except tomllib.TOMLDecodeError as err:
        raise error(f"{path}: not TOML ({err})") from None
