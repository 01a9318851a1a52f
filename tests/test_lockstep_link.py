"""Lockstep against vehicles that get it wrong, and against stations that do not know it.

The vehicles here are played by a thread on the far end of a pty (the station's loop blocks
while the vehicle runs a grant, so a vehicle in the same loop could never answer)."""

import contextlib
import json
import os
import pty
import select
import threading
import time
import tty
from collections.abc import Iterator

import pytest

import protocol as p
import station.runtime.lockstep as lockstep
from protocol.out_of_band import OutOfBandSplitter
from station.runtime.link import VehicleLink
from station.runtime.sim_process import SimProcess

pytestmark = pytest.mark.asyncio

OFFERS = p.HelloAck(flags=p.HELLO_ACK_FLAG_SIMULATOR | p.HELLO_ACK_FLAG_LOCKSTEP)


class _ThreadVehicle(threading.Thread):
    """Answers HELLO, engages, and answers the first `honest` grants; after them it answers
    each grant with `then` (None: not at all)."""

    def __init__(self, master: int, honest: int, then: p.Result | None, junk: bytes = b"") -> None:
        super().__init__(daemon=True)
        self.master, self.honest, self.then, self.junk = master, honest, then, junk
        self.heard: list[p.Message] = []
        self.stopping = False

    def run(self) -> None:
        splitter, decoder, seq = OutOfBandSplitter(), p.MessageDecoder(), p.SeqCounter()
        now, grants = 0, 0
        while not self.stopping:
            if not select.select([self.master], [], [], 0.05)[0]:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            for piece in splitter.feed(data):
                if isinstance(piece, bytes):
                    for msg in decoder.feed(piece):
                        self.heard.append(msg)
                        if isinstance(msg, p.Hello):
                            os.write(self.master, seq.frame(OFFERS)[1])
                    continue
                msg = p.decode(piece)
                self.heard.append(msg)
                if isinstance(msg, p.SimLockstep):
                    os.write(self.master, p.SimClock(0).to_frame(0))
                elif isinstance(msg, p.SimStep):
                    grants += 1
                    if grants <= self.honest:
                        now = msg.until_us
                        os.write(self.master, self.junk + p.SimClock(now).to_frame(0))
                    elif self.then is not None:
                        os.write(self.master, p.SimClock(now, self.then).to_frame(0))


@contextlib.contextmanager
def _vehicle(
    honest: int, then: p.Result | None, junk: bytes = b""
) -> Iterator[tuple[_ThreadVehicle, str]]:
    master, slave = pty.openpty()
    tty.setraw(slave)
    vehicle = _ThreadVehicle(master, honest, then, junk)
    vehicle.start()
    try:
        yield vehicle, os.ttyname(slave)
    finally:
        vehicle.stopping = True
        vehicle.join(1)
        for fd in (master, slave):
            with contextlib.suppress(OSError):
                os.close(fd)


def _heard_zero_and_disarm(vehicle: _ThreadVehicle) -> bool:
    for _ in range(200):  # the thread reads what the station said last
        if p.MotorCmd((0,) * 6) in vehicle.heard and p.Arm(False) in vehicle.heard:
            return True
        time.sleep(0.01)
    return False


async def _engaged(port: str) -> VehicleLink:
    link = VehicleLink(port, lockstep=True)
    await link.open()
    info = await link.handshake()
    assert info.lockstep
    await link.engage()
    return link


async def test_a_grant_the_vehicle_will_not_honour_is_one_line_and_the_motors_zeroed() -> None:
    with _vehicle(honest=3, then=p.Result.BAD_VALUE) as (vehicle, port):
        link = await _engaged(port)
        with pytest.raises(p.LinkError, match="would not honour the grant to t=") as err:
            for _ in range(10):
                await link.clock.sleep(0.1)
                if link.error:
                    raise link.error
        assert "answered BAD_VALUE" in str(err.value)
        await link.close()
        assert link.clock.kind == "lockstep"
        assert _heard_zero_and_disarm(vehicle)


async def test_a_vehicle_that_stops_answering_grants_is_named(monkeypatch) -> None:
    monkeypatch.setattr(lockstep, "GRANT_TIMEOUT_S", 0.5)
    with _vehicle(honest=2, then=None) as (vehicle, port):
        link = await _engaged(port)
        with pytest.raises(p.LinkTimeoutError, match="stopped answering lockstep grants"):
            for _ in range(10):
                await link.clock.sleep(0.1)
                if link.error:
                    raise link.error
        await link.close()
        # once the link has failed its timers run on the wall clock again, and the motors
        # are commanded to zero all the same (a vehicle that stalls may still hear)
        assert _heard_zero_and_disarm(vehicle)


async def test_malformed_out_of_band_frames_are_counted_and_survived() -> None:
    """Before each answer the vehicle sends a SIM_STEP (the station's to send) and a
    SIM_CLOCK one byte short: each is counted, and the grants go on."""
    short = p.encode(0, p.MsgType.SIM_CLOCK, bytes(8))
    junk = p.SimStep(5).to_frame(0) + short
    with _vehicle(honest=1000, then=None, junk=junk) as (_, port):
        link = await _engaged(port)
        for _ in range(5):
            await link.clock.sleep(0.1)
        assert link.error is None and link.stepper is not None
        assert link.stepper.grants >= 5
        assert link.stats.undecodable == 2 * link.stepper.grants  # two before each answer
        await link.close()


async def test_engaging_a_vehicle_that_does_not_offer_lockstep_is_one_line() -> None:
    with SimProcess("--time-scale", "4") as sim:
        link = VehicleLink(sim.port, lockstep=True)
        await link.open()
        with pytest.raises(p.LinkError, match="does not offer lockstep: it answered SIM_LOCKSTEP"):
            await link.engage()
        await link.close(zero_motors=False)


async def test_a_station_that_does_not_know_lockstep_is_served_in_real_time(tmp_path) -> None:
    """A station left a vehicle engaged (it was killed, say); the next one knows nothing of
    lockstep and just says HELLO: after 2 s with no grant the vehicle runs in real time
    again and answers it."""
    summary = tmp_path / "sim.json"
    with SimProcess("--lockstep", "--summary-json", str(summary)) as sim:
        fd = os.open(sim.port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd)
        os.write(fd, p.SimLockstep(True).to_frame(0))
        assert select.select([fd], [], [], 5)[0]
        assert [p.decode(f) for f in p.Decoder().feed(os.read(fd, 100))] == [p.SimClock(0)]
        os.close(fd)
        link = VehicleLink(sim.port)
        await link.open()
        info = await link.handshake()
        assert info.lockstep
        await link.close(zero_motors=False)
    left = json.loads(summary.read_text())["lockstep"]["left"]
    assert left == ["a HELLO waited 2 s (wall) with no grant after it: its station does not "
                    "know lockstep"]  # fmt: skip
