"""The command stream on a real asyncio link over a pty: what a command the vehicle never
got would have done is carried into the next one sent."""

import asyncio
import contextlib
import itertools
import os
import pty
import tty
from collections.abc import AsyncIterator

import pytest

import protocol as p
from station.runtime.link import VehicleLink
from station.runtime.streamer import CommandStreamer
from tests.processes import resume, stop

# real time on the wall clock: on one worker with the other such tests (pyproject's addopts)
pytestmark = [pytest.mark.asyncio, pytest.mark.xdist_group("wallclock")]


@contextlib.asynccontextmanager
async def station_link() -> AsyncIterator[tuple[VehicleLink, int]]:
    """The station's link on one end of a pty; the other end (returned) reads what it sends."""
    master, slave = pty.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    # the other end never answers: the link's silence watchdog is not what these test
    link = VehicleLink(os.ttyname(slave), 9600, silence_s=60.0)
    await link.open()
    try:
        yield link, master
    finally:
        await link.close(zero_motors=False)
        os.close(master)
        os.close(slave)


async def _sent_commands(master: int, n: int) -> list[tuple[int, ...]]:
    decoder = p.MessageDecoder()
    got: list[tuple[int, ...]] = []
    for _ in range(500):
        try:
            data = os.read(master, 4096)
        except BlockingIOError:
            data = b""
        got += [m.commands for m in decoder.feed(data) if isinstance(m, p.MotorCmd)]
        if len(got) >= n:
            return got
        await asyncio.sleep(0.01)
    return got


async def test_a_held_command_is_carried_into_the_next_and_saturation_carries_on() -> None:
    async with station_link() as (link, master):
        streamer = CommandStreamer(link, 50.0)
        streamer._send((10,) * 6)
        streamer._hold_instead((20,) * 6)  # the vehicle held 10 where 20 was meant: 10 short
        streamer._send((30,) * 6)  # so 40 goes out
        streamer._hold_instead((100,) * 6)  # held 40 where 100 was meant: 60 short
        streamer._send((120,) * 6)  # 180 wanted: 127 goes out, 53 still owed
        streamer._send((0,) * 6)
        sent = await _sent_commands(master, 4)
    assert [c[0] for c in sent[:4]] == [10, 40, 127, 53]
    # what the vehicle applied, slot by slot (it held the last command where a frame came
    # late), adds up to what was meant
    first, second, third, fourth = (c[0] for c in sent[:4])
    applied = [first, first, second, second, third, fourth]
    assert sum(applied) == sum([10, 20, 30, 100, 120, 0])


async def test_a_stall_is_carried_but_a_new_source_starts_from_zero() -> None:
    """The station stalls once mid-flight (its source blocks for 3.5 periods): the commands it
    skipped are owed to the next one. Then the source changes (a Level 2 switch zeroes the
    props): what was owed is dropped, and zeros go out at once."""
    async with station_link() as (link, master):
        # 200 ms slots: only the stall skips (on four test workers over two cores a 100 ms
        # slot was now and then missed besides it, as in the test below)
        streamer = CommandStreamer(link, 5.0)
        stalled = []

        def flight(t: float) -> tuple[int, ...]:
            if not stalled and t > streamer.t0 + 0.5:
                stalled.append(t)
                import time

                time.sleep(0.7)  # the stall itself (3.5 periods); nothing is timed against it
            return (round((t - streamer.t0) * 5),) * 6  # the slot number: a ramp

        streamer.hand(flight)
        task = asyncio.create_task(streamer.run())
        sent = await _sent_commands(master, 8)
        streamer.hand(lambda t: (0,) * 6)
        await asyncio.sleep(0)
        after = await _sent_commands(master, 3)
        streamer.stop()
        await task
    m = streamer.missed
    assert m >= 2
    firsts = [c[0] for c in sent]
    # the vehicle held h through the m skipped slots meant to be h+1..h+m: it is owed
    # 1+2+...+m, which the next command (h+m+1) carries
    owed = m * (m + 1) // 2
    jumps = [b - a for a, b in itertools.pairwise(firsts)]
    at = jumps.index(max(jumps))
    assert jumps[at] == m + 1 + owed
    assert jumps[at + 1] == 1 - owed  # paid: the ramp goes on from its own value
    assert set(jumps[:at] + jumps[at + 2 :]) == {1}
    zeros_from = next(i for i, c in enumerate(after) if c[0] == 0)
    assert all(c == (0,) * 6 for c in after[zeros_from:])


async def test_zeroing_mid_stall_drops_what_was_owed() -> None:
    """A Level 2 switch arrives during the stall: the props are zeroed at once, with nothing
    of the interrupted script's debt sent after it."""
    async with station_link() as (link, master):
        # 200 ms slots: on a loaded machine (four test workers on two cores) a 100 ms slot
        # was now and then missed before the stall, which is not what this test is about
        streamer = CommandStreamer(link, 5.0)

        def zeros(t: float) -> tuple[int, ...]:
            return (0,) * 6

        def flight(t: float) -> tuple[int, ...]:
            slot = round((t - streamer.t0) * 5)
            if slot == 3:
                import time

                time.sleep(0.7)  # slots 4 and 5 are skipped: 1 + 2 owed ...
                streamer.hand(zeros)  # ... when the switch comes
            return (slot,) * 6

        streamer.hand(flight)
        task = asyncio.create_task(streamer.run())
        sent = await _sent_commands(master, 7)
        streamer.stop()
        await task
    firsts = [c[0] for c in sent]
    assert firsts[:4] == [0, 1, 2, 3]
    assert firsts[4:] == [0] * len(firsts[4:])


STEP_END = 160  # the paid-back step: slots 10 to 159 at 50 Hz
STALL_ATTEMPTS = 3


async def _stalled_step(folder) -> tuple[int, int]:
    """One flight of the step with scamp-sim stopped at its first command: the ledger's
    mismatches and the sum of prop 1's commands the vehicle applied (its truth log)."""
    import json
    import time

    from station.runtime.sim_process import SimProcess

    folder.mkdir()
    truth = folder / "truth.jsonl"
    with SimProcess("--truth-log", str(truth), "--lag", "0", "--delay", "0") as sim:
        assert sim._proc is not None
        pid = sim._proc.pid
        link = VehicleLink(sim.port, 9600)
        await link.open()
        await link.handshake()
        await link.expect_ok(p.SetRate(p.MsgType.STATUS, 40))
        await link.arm()
        streamer = CommandStreamer(link, 50.0)
        stalls: list[int] = []

        def step(t: float) -> tuple[int, ...]:
            k = round((t - streamer.t0) * 50)
            if k >= 10 and not stalls:
                stalls.append(k)
                stop(pid)  # the command for slot 10 waits in the pty
            elif k >= 11 and len(stalls) == 1:
                stalls.append(k)
                time.sleep(0.3)  # the station stalled too; nothing is timed against it
                resume(pid)
            return (60 if 10 <= k < STEP_END else 0,) * 6

        streamer.hand(step)
        task = asyncio.create_task(streamer.run())
        await link.clock.sleep(0.2)
        await link.clock.sleep_until(streamer.t0 + STEP_END / 50 + 1.3)
        streamer.stop()
        await task
        await link.disarm()
        await link.close(zero_motors=False)
    ticks = [json.loads(line) for line in truth.read_text().splitlines()[1:]]
    assert streamer.ledger is not None
    return streamer.ledger.mismatches, sum(r["cmd"][0] for r in ticks)


async def test_a_command_the_vehicle_took_late_is_paid_back_from_what_status_shows(
    tmp_path,
) -> None:
    """scamp-sim is stopped (SIGSTOP) just before the station sends the first command of a
    step from 0 to 60; the station then stalls 0.3 s itself and scamp-sim runs again as it
    wakes, as a machine stalls both. The vehicle reads the command only then, and sat on 0
    through ticks the station believed at 60 (about 15 of them: 900 short). STATUS shows which
    command it was on (last_cmd_seq): the stream pays the difference back, and over the flight
    the vehicle applies what the script asked, to within a few ticks of the step. The step
    lasts 3 s, so that the payback has time for STATUS delayed by a loaded machine (a step of
    1 s was once over before any was paid back: 2,040 of 3,000).

    On a loaded machine the stop may land after the vehicle has read the command (seen once
    in CI: no mismatch at all), and a stall of the machine's own beside the test's may leave
    the payback short (seen once in CI: 8,040 of 9,000). Such a flight is flown again, up to
    STALL_ATTEMPTS in all: the test holds one flight that made the vehicle late to what the
    script asked; a stream that never paid back fails every flight."""
    # unpaid, the stall would have cost about 15 ticks of 60 (900). The ledger takes the
    # lag between two STATUS as small as they allow, so a stall of the machine's own
    # besides the test's can leave a tick or so unpaid (seen once: 2,813)
    asked = (STEP_END - 10) * 60
    flights = []
    for attempt in range(STALL_ATTEMPTS):
        mismatches, applied = await _stalled_step(tmp_path / f"flight-{attempt}")
        flights.append((mismatches, applied))
        if mismatches > 0 and abs(applied - asked) <= 4 * 60:
            break
    mismatches, applied = flights[-1]
    assert mismatches > 0, f"no flight made the vehicle late: {flights}"
    assert abs(applied - asked) <= 4 * 60, f"the script asked {asked}; flights {flights}"


@pytest.mark.parametrize(("baud", "limit_hz"), [(9600, 71.6), (19200, 143.3)])
async def test_a_rate_the_line_cannot_carry_is_refused_with_the_budget(
    baud: int, limit_hz: float
) -> None:
    """MOTOR_CMD is 13 bytes; 9600 baud carries 960 bytes/s, of which the stream may take
    97%: 71.6 Hz at most. One over is refused, naming the bytes it needs and the limit."""
    link = VehicleLink("/dev/null-never-opened", baud)
    CommandStreamer(link, limit_hz - 0.05)
    with pytest.raises(p.LinkError, match=rf"at {baud} baud .* at most {limit_hz} Hz"):
        CommandStreamer(link, limit_hz + 0.1)
    with pytest.raises(p.LinkError, match="stream rate 0 Hz"):
        CommandStreamer(link, 0)


async def test_with_nothing_to_command_it_sends_heartbeats_at_5_hz() -> None:
    async with station_link() as (link, master):
        streamer = CommandStreamer(link, 50.0)
        task = asyncio.create_task(streamer.run())  # its default source commands nothing
        decoder = p.MessageDecoder()
        got: list[p.Message] = []
        while len(got) < 4:
            await asyncio.sleep(0.05)
            with contextlib.suppress(BlockingIOError):
                got += [m for m in decoder.feed(os.read(master, 4096)) if isinstance(m, p.Message)]
        streamer.stop()
        await task
    assert all(isinstance(m, p.Heartbeat) for m in got)
    # one in every ten 20 ms deadlines: the deadlines passed tell, whatever the wall clock did
    assert len(streamer.lateness) >= 10 * (len(got) - 1)


async def test_deadlines_are_absolute_so_lateness_does_not_add_up() -> None:
    """However late each frame left, the next deadline is t0 + k * period on the vehicle
    clock: k frames after the start the stream is on frame k (or skipped to it), not behind
    by the sum of its lateness."""
    async with station_link() as (link, _master):
        streamer = CommandStreamer(link, 50.0)
        streamer.hand(lambda t: (1,) * 6)
        task = asyncio.create_task(streamer.run())
        await asyncio.sleep(1.0)
        streamer.stop()
        await task
        elapsed = link.clock.now() - streamer.t0
    deadlines = streamer.sent + streamer.missed + streamer.too_late
    assert abs(deadlines - elapsed * 50) <= 2  # however late, the lateness did not add up
