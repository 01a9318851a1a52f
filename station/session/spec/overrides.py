"""`--set key=value`: one session key changed before the session file is read.

A key names a place in the file's tables, as its errors name them: `sim.ber`,
`vehicle.lag`, `maneuver[1].tf` (the first [[maneuver]]), `fault[2].at`. The value is
written as in TOML (`20`, `1e-4`, `"DEAD"`, `[0, 5, 0]`, `true`); a bare word is a string.
The session is then read as if the file said so, and checked as always: a key the file
cannot have, or a value it cannot take, is one line naming it.
"""

from __future__ import annotations

import re
import tomllib
from typing import Any

from protocol import ScampError
from scamp_cli.json_documents import JsonObject

_PART = re.compile(r"([A-Za-z0-9_-]+)(?:\[(-?\d+)\])?$")  # a TOML bare key, or key[N]


class OverrideError(ScampError, ValueError):
    """A --set that cannot be applied (its form, or a table it names that is not there)."""


def parse(text: str) -> tuple[str, Any]:
    """`key=value` as (key, value)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise OverrideError(f"--set {text!r}: must be key=value, e.g. maneuver[1].tf=20")
    return key, parse_value(raw.strip())


def parse_value(raw: str) -> Any:
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw  # a bare word: a string


def split_key(key: str) -> list[tuple[str, int | None]]:
    parts = []
    for part in key.split("."):
        m = _PART.match(part)
        if m is None:
            raise OverrideError(f"--set {key}: {part!r} is not a key (name, or name[N])")
        index = None if m.group(2) is None else int(m.group(2))
        if index is not None and index < 1:
            raise OverrideError(
                f"--set {key}: tables are counted from 1, as in the file's errors "
                f"({m.group(1)}[1] is the first [[{m.group(1)}]])"
            )
        parts.append((m.group(1), index))
    return parts


def apply(data: JsonObject, key: str, value: Any) -> None:
    """Set `key` in the parsed file `data` (in place), making the tables it names."""
    parts = split_key(key)
    node: Any = data  # each table on the way down, made where it is missing
    for depth, (name, index) in enumerate(parts):
        last = depth == len(parts) - 1
        if index is None:
            if last:
                node[name] = value
                return
            child = node.setdefault(name, {})
            if not isinstance(child, dict):
                raise OverrideError(f"--set {key}: {name} is a value, not a table")
            node = child
            continue
        tables = node.get(name)
        if not isinstance(tables, list) or index > len(tables):
            have = len(tables) if isinstance(tables, list) else 0
            raise OverrideError(f"--set {key}: the session has {have} [[{name}]] table(s)")
        if last:
            raise OverrideError(f"--set {key}: name a key of {name}[{index}], e.g. {key}.at")
        table = tables[index - 1]
        if not isinstance(table, dict):
            raise OverrideError(f"--set {key}: {name}[{index}] is not a table")
        node = table


def assignment(key: str, value: Any) -> str:
    """The --set argument that sets `key` to `value` (for a command that reruns a run)."""
    return f"{key}={_toml(value)}"


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)
