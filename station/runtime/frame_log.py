"""Every frame sent and received, one JSON line each with its timestamps, flushed as it goes
(a crash loses nothing already written)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

import protocol as p


def describe(message: p.Message | p.Undecodable) -> dict[str, object]:
    if isinstance(message, p.Undecodable):
        return {
            "msg": f"0x{message.frame.type:02X}",
            "error": str(message.error),
            "payload": message.frame.payload.hex(),
        }
    return {"msg": message.TYPE.name, **_fields(message)}


def _fields(message: p.Message) -> dict[str, object]:
    """A message's fields as JSON takes them: enums by name, bytes (a nonce) in hex, a
    message inside another (HELLO_ACK in HELLO_ACK_SIGNED) as its own fields."""
    fields: dict[str, object] = {}
    for name in _field_names(type(message)):
        value = getattr(message, name)
        if isinstance(value, p.Message):
            fields[name] = _fields(value)
        elif isinstance(value, bytes):
            fields[name] = value.hex()
        else:
            fields[name] = value.name if hasattr(value, "name") else value
    return fields


_FIELD_NAMES: dict[type[p.Message], tuple[str, ...]] = {}


def _field_names(kind: type[p.Message]) -> tuple[str, ...]:
    """A message type's fields, in order (dataclasses.fields, looked up once a type: the
    frame log writes every frame on the stream's loop)."""
    names = _FIELD_NAMES.get(kind)
    if names is None:
        names = _FIELD_NAMES[kind] = tuple(f.name for f in dataclasses.fields(kind))
    return names


class FrameLog:
    """`on_error(file name, error)`: a write failed (a full disk); the log stops there,
    every line before it whole."""

    def __init__(
        self,
        path: str | Path | None,
        on_error: Callable[[str, OSError], None] | None = None,
    ) -> None:
        self._out: TextIO | None = open(path, "w") if path else None  # noqa: SIM115
        self._path = Path(path) if path else None
        self._name = self._path.name if self._path else ""
        self._on_error = on_error
        self._whole = 0  # bytes of whole lines written

    def write(
        self, direction: str, seq: int | None, message: p.Message | p.Undecodable, vehicle_t: float
    ) -> None:
        if self._out is None:
            return
        record: dict[str, object] = {
            "wall": round(time.time(), 6),
            "vehicle_t": round(vehicle_t, 4),
            "dir": direction,
            "seq": seq,
        }
        described = describe(message)
        name = str(described["msg"])
        for key, value in described.items():
            # a field named like the frame's own keys (ACK's seq) is prefixed: ack_seq
            record[f"{name.lower()}_{key}" if key in record else key] = value
        line = json.dumps(record, default=list) + "\n"  # ASCII: a character a byte
        try:
            self._out.write(line)
            self._out.flush()
            self._whole += len(line)
        except OSError as err:
            self._give_up(err)

    def _give_up(self, err: OSError) -> None:
        out, self._out = self._out, None
        if out is not None:
            with contextlib.suppress(OSError):  # what was buffered is lost
                out.close()
        if self._path is not None:  # a line the disk took only part of is taken back
            with contextlib.suppress(OSError):
                os.truncate(self._path, self._whole)
        if self._on_error is not None:
            self._on_error(self._name, err)

    def close(self) -> None:
        if self._out is not None:
            try:
                self._out.close()
            except OSError as err:
                self._give_up(err)
            self._out = None
