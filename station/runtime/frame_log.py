"""Every frame sent and received, one JSON line each with its timestamps, flushed as it goes
(a crash loses nothing already written)."""

from __future__ import annotations

import dataclasses
import json
import time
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
    fields = {}
    for f in dataclasses.fields(message):
        name = f.name
        value = getattr(message, name)
        fields[name] = value.name if hasattr(value, "name") else value
    return {"msg": message.TYPE.name, **fields}


class FrameLog:
    def __init__(self, path: str | Path | None) -> None:
        self._out: TextIO | None = open(path, "w") if path else None  # noqa: SIM115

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
        self._out.write(json.dumps(record, default=list) + "\n")
        self._out.flush()

    def close(self) -> None:
        if self._out is not None:
            self._out.close()
            self._out = None
