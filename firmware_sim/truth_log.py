"""Ground truth, one JSON line a tick: pose, prop speeds and commands, faults, mode."""

from __future__ import annotations

import dataclasses
import json
import sys
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from .emulator import Emulator, EmulatorConfig


class TruthLog:
    """A write that fails (a full disk) stops the log, said once on stderr; the vehicle
    goes on, as a vehicle's own recorder failing would not stop its firmware."""

    def __init__(self, out: TextIO, config: EmulatorConfig) -> None:
        self._out: TextIO | None = out
        settings = dataclasses.asdict(config)
        del settings["key"]  # a key is never written
        if settings["body"] is None:  # the kinematic vehicle's header, as it always was
            del settings["body"]
        if config.key is None:  # ... and an unsigned one's
            del settings["key_id"], settings["require_signed"]
        header = {"kind": "header", "config": settings}
        self._put(json.dumps(header) + "\n")

    def _put(self, line: str) -> None:
        if self._out is None:
            return
        try:
            self._out.write(line)
        except OSError as err:
            self._out = None
            print(f"scamp-sim: truth log stopped: {err.strerror}", file=sys.stderr, flush=True)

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
        velocity = getattr(body, "velocity", None)
        if velocity is not None:  # a body in water: its velocity too (Fossen's order)
            record["nu"] = [round(x, 9) for x in velocity]
        self._put(json.dumps(record) + "\n")

    def close(self) -> None:
        if self._out is not None:
            try:
                self._out.flush()
            except OSError as err:
                self._out = None
                print(f"scamp-sim: truth log stopped: {err.strerror}", file=sys.stderr)
