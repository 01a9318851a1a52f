"""The vehicle's side of lockstep (docs/protocol.md): its clock stands still until granted.

IO-free, like the Emulator it drives: the pty server hands it each out-of-band frame the
station sent, and writes back what it returns. SIM_LOCKSTEP 1 restarts the vehicle (a new
Emulator from `reboot`, its clock at 0) so that a session in lockstep starts from the same
state on every run; SIM_STEP runs the firmware loop up to the granted time, or to the moment
a frame it sends is whole at the station, and answers SIM_CLOCK with the time reached,
after the bytes that left the vehicle's port by then.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import protocol as p

from .emulator import Emulator


@dataclass(slots=True)
class LockstepStats:
    engagements: int = 0
    grants: int = 0
    refused: int = 0  # grants answered BAD_VALUE or DENIED
    left: list[str] = field(default_factory=list)  # why lockstep ended, each time

    def as_dict(self) -> dict[str, object]:
        return {
            "engagements": self.engagements,
            "grants": self.grants,
            "refused": self.refused,
            "left": self.left,
        }


class Lockstep:
    def __init__(self, reboot: Callable[[], Emulator]) -> None:
        self.reboot = reboot
        self.engaged = False
        self.now_us = 0  # where the clock stands while engaged
        self.stats = LockstepStats()

    @property
    def now_s(self) -> float:
        return self.now_us / 1e6

    def handle(self, frame: p.Frame, emu: Emulator) -> tuple[Emulator, bytes]:
        """One out-of-band frame from the station: the vehicle from now on (a new one after
        SIM_LOCKSTEP 1) and the bytes to write back."""
        try:
            msg = p.decode(frame)
        except p.ProtocolError as err:
            emu.referee.record(emu.time_s, "bad_frame", f"out-of-band frame: {err}")
            return emu, b""
        if isinstance(msg, p.SimLockstep):
            if msg.engage:
                emu = self.reboot()
                self.engaged, self.now_us = True, 0
                self.stats.engagements += 1
                return emu, _clock(0)
            if not self.engaged:
                return emu, _clock(p.microseconds(emu.time_s))
            self.leave("the station left lockstep")
            return emu, _clock(self.now_us)
        if isinstance(msg, p.SimStep):
            return emu, self._step(msg.until_us, emu)
        emu.referee.record(emu.time_s, "bad_frame", f"{type(msg).__name__} is the vehicle's")
        return emu, b""

    def leave(self, why: str) -> None:
        self.engaged = False
        self.stats.left.append(why)

    def _step(self, until_us: int, emu: Emulator) -> bytes:
        if not self.engaged:
            self.stats.refused += 1
            return _clock(p.microseconds(emu.time_s), p.Result.DENIED)
        if until_us < self.now_us:
            self.stats.refused += 1
            return _clock(self.now_us, p.Result.BAD_VALUE)
        reached = emu.advance(self.now_s, until_us / 1e6)
        self.now_us = max(self.now_us, min(until_us, p.microseconds(reached)))
        self.stats.grants += 1
        return emu.take_output(self.now_s) + _clock(self.now_us)


def _clock(time_us: int, result: p.Result = p.Result.OK) -> bytes:
    return p.SimClock(time_us, result).to_frame(0)  # out of band: no SEQ number
