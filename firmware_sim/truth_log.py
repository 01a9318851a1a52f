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
        try:
            line = _line(emu, now)
        except TypeError:  # a value not a plain float or int: json's own words for it
            line = None
        self._put(json.dumps(record(emu, now)) + "\n" if line is None else line)

    def close(self) -> None:
        if self._out is not None:
            try:
                self._out.flush()
            except OSError as err:
                self._out = None
                print(f"scamp-sim: truth log stopped: {err.strerror}", file=sys.stderr)


def record(emu: Emulator, now: float) -> dict[str, object]:
    """One tick's record, as its line holds it."""
    body = emu.body
    out: dict[str, object] = {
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
        out["nu"] = [round(x, 9) for x in velocity]
    return out


_float = float.__repr__  # what json.dumps writes of a float (TypeError for anything else)
_int = int.__repr__


def _line(emu: Emulator, now: float) -> str | None:
    """json.dumps(record(emu, now)) + newline, the same bytes, written out by hand: the
    vehicle writes one every tick, and json.dumps of a dict costs twice this. None where
    a number is not finite (json writes NaN and Infinity, repr nan and inf)."""
    body = emu.body
    numbers = (
        f'{{"t": {_float(round(now, 6))}, "p": [{", ".join(map(_float, body.position))}], '
        f'"q": [{", ".join(map(_float, body.attitude))}], '
        f'"speeds": [{", ".join([_float(round(s, 4)) for s in emu.props.speeds])}], '
        f'"cmd": [{", ".join(map(_int, emu.commands))}], '
    )
    velocity = getattr(body, "velocity", None)
    nu = "" if velocity is None else ", ".join([_float(round(x, 9)) for x in velocity])
    if "n" in numbers or "n" in nu:  # nan or inf
        return None
    if velocity is not None:
        nu = f', "nu": [{nu}]'
    faults = emu.props.faults
    written = (
        ", ".join(f'"{k}": {json.dumps([f.kind.name, f.value])}' for k, f in faults.items())
        if faults
        else ""
    )
    return (
        f'{numbers}"mode": "{emu.mode.name}", "prop_ok": {_int(emu.props.health_bits)}, '
        f'"faults": {{{written}}}{nu}}}\n'
    )
