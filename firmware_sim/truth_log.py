"""Ground truth, one JSON line a tick: pose, prop speeds and commands, faults, mode."""

from __future__ import annotations

import dataclasses
import json
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from .emulator import Emulator, EmulatorConfig


class TruthLog:
    def __init__(self, out: TextIO, config: EmulatorConfig) -> None:
        self._out = out
        header = {"kind": "header", "config": dataclasses.asdict(config)}
        out.write(json.dumps(header) + "\n")

    def write(self, emu: Emulator, now: float) -> None:
        body = emu.body
        record = {
            "t": round(now, 6),
            "p": body.position,
            "q": body.attitude,
            "speeds": [round(s, 4) for s in emu.props.speeds],
            "cmd": emu.commands,
            "mode": emu.mode.name,
            "prop_ok": emu.props.health_bits,
            "faults": {str(k): [f.kind.name, f.value] for k, f in emu.props.faults.items()},
        }
        self._out.write(json.dumps(record) + "\n")

    def close(self) -> None:
        self._out.flush()
