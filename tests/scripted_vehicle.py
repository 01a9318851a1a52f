"""A vehicle played by a test on the far end of a pty, to put the station's link through what
scamp-sim never does on its own: another protocol version, a HELLO it ignores, an ARM it
never answers, garbage, silence, a port it closes."""

from __future__ import annotations

import asyncio
import contextlib
import os
import pty
import tty
from collections.abc import AsyncIterator
from dataclasses import dataclass, field

import protocol as p


@dataclass
class ScriptedVehicle:
    """Answers HELLO with `hello_ack` and every request with ACK OK, except for the first
    `ignore_hellos` HELLOs after `ignore_hellos_after` answered ones and, with
    `answer_arm` False, any ARM. Everything it was sent is kept in `heard`, in order."""

    master: int
    hello_ack: p.HelloAck = field(default_factory=lambda: p.HelloAck(firmware_id="SCRIPTED"))
    ignore_hellos: int = 0
    ignore_hellos_after: int = 0
    answer_arm: bool = True
    heard: list[p.Message] = field(default_factory=list)
    seq: p.SeqCounter = field(default_factory=p.SeqCounter)
    _decoder: p.Decoder = field(default_factory=p.Decoder)
    _hellos: int = 0

    def send(self, message: p.Message) -> None:
        self.send_raw(self.seq.frame(message)[1])

    def send_raw(self, data: bytes) -> None:
        os.write(self.master, data)

    def heard_of(self, kind: type[p.Message]) -> list[p.Message]:
        return [m for m in self.heard if isinstance(m, kind)]

    async def serve(self) -> None:
        while True:
            try:
                data = os.read(self.master, 4096)
            except BlockingIOError:
                await asyncio.sleep(0.005)
                continue
            except OSError:  # the station closed its end of the pty
                return
            if not data:  # ... or of the socket
                return
            for frame in self._decoder.feed(data):
                msg = p.decode(frame)
                self.heard.append(msg)
                self._answer(msg, frame.seq)

    def _answer(self, msg: p.Message, seq: int) -> None:
        if isinstance(msg, p.HelloSigned):  # a version-1 vehicle that knows no signing
            self.send(p.Ack(seq, int(msg.TYPE), p.Result.UNKNOWN_TYPE))
            return
        if isinstance(msg, p.Hello):
            index, self._hellos = self._hellos, self._hellos + 1
            first_ignored = self.ignore_hellos_after
            if not first_ignored <= index < first_ignored + self.ignore_hellos:
                self.send(self.hello_ack)
            return
        if isinstance(msg, p.Arm) and not self.answer_arm:
            return
        if isinstance(msg, (p.Arm, p.SetRate, p.SimReset, p.SimCurrent, p.SimFault)):
            self.send(p.Ack(seq, int(msg.TYPE), p.Result.OK))


@contextlib.asynccontextmanager
async def scripted_vehicle(**options: object) -> AsyncIterator[tuple[ScriptedVehicle, str]]:
    """A ScriptedVehicle serving the master end of a new pty; yields it and the slave's path,
    the port a station opens."""
    master, slave = pty.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    vehicle = ScriptedVehicle(master, **options)  # type: ignore[arg-type]
    task = asyncio.create_task(vehicle.serve())
    try:
        yield vehicle, os.ttyname(slave)
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        for fd in (master, slave):
            with contextlib.suppress(OSError):
                os.close(fd)
