"""The type of a JSON document (summary.json, sim-summary.json, a profile's tables), so that
a document written or passed on is typed as one rather than as `dict[str, Any]`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TypeAlias

JsonScalar: TypeAlias = bool | int | float | str | None
#: read-only containers, so that a `list[float]` or a `dict[str, str]` is a JSON value
JsonValue: TypeAlias = JsonScalar | Sequence["JsonValue"] | Mapping[str, "JsonValue"]
#: a document's top level, as it is built up before it is written
JsonObject: TypeAlias = dict[str, JsonValue]


def table(doc: Mapping[str, JsonValue], key: str) -> Mapping[str, JsonValue]:
    """doc[key] where it is an object, else an empty one (a document from an older version,
    or one cut short)."""
    value = doc.get(key)
    return value if isinstance(value, Mapping) else {}


def array(doc: Mapping[str, JsonValue], key: str) -> Sequence[JsonValue]:
    """doc[key] where it is an array, else an empty one."""
    value = doc.get(key)
    return value if isinstance(value, Sequence) and not isinstance(value, str) else ()


def number(value: JsonValue) -> float | None:
    """A JSON number as a float (not a boolean), else None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def text(value: JsonValue) -> str | None:
    """A JSON string, else None."""
    return value if isinstance(value, str) else None
