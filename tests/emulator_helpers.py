"""Drive an Emulator on its virtual clock the way a station would, with no pty."""

from __future__ import annotations

import protocol as p
from firmware_sim import Emulator, EmulatorConfig


class VirtualStation:
    def __init__(self, **config: object) -> None:
        self.emu = Emulator(EmulatorConfig(**config))  # type: ignore[arg-type]
        self.seq = p.SeqCounter()
        self.decoder = p.Decoder()
        self.received: list[p.Message] = []

    def send(self, message: p.Message) -> int:
        seq, wire = self.seq.frame(message)
        self.emu.receive(wire)
        return seq

    def run(self, seconds: float) -> list[p.Message]:
        self.emu.run_until(self.emu.time_s + seconds)
        new = [p.decode(f) for f in self.decoder.feed(self.emu.take_output())]
        self.received += new
        return new

    def arm(self) -> None:
        self.send(p.Arm(True))
        self.run(0.1)

    def stream(self, commands: tuple[int, ...], seconds: float, rate_hz: float = 50) -> None:
        """MOTOR_CMD at rate_hz for `seconds` of vehicle time."""
        n = round(seconds * rate_hz)
        for _ in range(n):
            self.send(p.MotorCmd(commands))
            self.emu.run_until(self.emu.time_s + 1.0 / rate_hz)
        self.received += [p.decode(f) for f in self.decoder.feed(self.emu.take_output())]

    def statuses(self) -> list[p.Status]:
        return [m for m in self.received if isinstance(m, p.Status)]
