"""The emulator's pty loop: bytes it could only read late (it was stalled) reach the firmware
tick by tick, as they are presumed to have arrived, not all at the first late tick, and not
before the station can have sent them."""

import json
import os
import signal
import time

import pytest

import protocol as p
from firmware_sim.pty_server import LateBytes, WriterPace
from station.sim_process import SimProcess


def test_late_bytes_are_handed_over_as_their_estimated_arrival_passes() -> None:
    # the writer's pace (100 bytes/s) fills the whole span since the pty was last seen empty
    late = LateBytes(bytes(range(100)), since=10.0, read_at=11.0, rate=100.0)
    assert late.due(9.0) == b""  # nothing had come before the pty was last seen empty
    assert late.due(10.25) == bytes(range(25))
    assert late.due(10.25) == b""  # handed over once
    assert late.due(10.5) == bytes(range(25, 50))
    assert not late.done
    assert late.due(12.0) == bytes(range(50, 100))  # all of it once it was read
    assert late.done


def test_bytes_read_at_once_are_all_due() -> None:
    late = LateBytes(b"abc", since=5.0, read_at=5.0, rate=100.0)
    assert late.due(4.0) == b"abc"


def test_few_late_bytes_are_presumed_to_have_come_just_before_they_were_read() -> None:
    # a writer stalled with the emulator sent one frame on waking: at its pace of 8
    # bytes/s, 8 bytes took 1 s, not the 2 s since the pty was last seen empty
    late = LateBytes(bytes(range(8)), since=10.0, read_at=12.0, rate=8.0)
    assert late.due(10.9) == b""
    assert late.due(11.5) == bytes(range(4))
    assert late.due(12.0) == bytes(range(4, 8))


def test_the_writers_pace_is_bounded_by_the_line() -> None:
    pace = WriterPace(line_rate=960.0)
    assert pace.rate() == 960.0  # nothing seen yet: as fast as the line
    for k in range(10):
        pace.add(0.02 * k, 13)  # a MOTOR_CMD every 20 ms
    assert pace.rate() == pytest.approx(650.0)
    for k in range(40):
        pace.add(1.0 + 0.001 * k, 50)  # a burst faster than the line
    assert pace.rate() == 960.0


def _ticks(truth_file) -> list[dict]:
    return [json.loads(line) for line in truth_file.read_text().splitlines()[1:]]


def _vehicle_to_wall(statuses: list[tuple[int, float]]) -> float:
    """Wall time of vehicle time 0: the least delayed STATUS gives it (it is stamped, then
    sent), less its line time."""
    return min(wall - ms / 1000 for ms, wall in statuses) - 25 / 960


def test_a_stalled_emulator_applies_no_command_before_it_was_sent(tmp_path) -> None:
    """scamp-sim is stopped for 0.2 s (SIGSTOP, as a loaded machine stalls it) while a
    station streams a ramp of MOTOR_CMDs at 50 Hz. When it runs again it catches up on the
    ticks it missed; each of them must apply a command sent before that tick's own time,
    not one that came after it (as reading everything at the first late tick would)."""
    truth_file = tmp_path / "truth.jsonl"
    sent: list[tuple[int, float]] = []  # (ramp value, wall time sent)
    statuses: list[tuple[int, float]] = []  # (time_ms, wall time received)
    decoder = p.MessageDecoder()
    with SimProcess("--truth-log", str(truth_file), "--lag", "0", "--delay", "0") as sim:
        assert sim._proc is not None
        fd = os.open(sim.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        seq = p.SeqCounter()
        os.write(fd, seq.frame(p.Arm(True))[1])
        start = time.monotonic()
        for k in range(1, 101):
            value = k % 100 + 1
            os.write(fd, seq.frame(p.MotorCmd((value,) * 6))[1])
            sent.append((value, time.monotonic()))
            if k == 50:
                os.kill(sim._proc.pid, signal.SIGSTOP)
            if k == 60:
                os.kill(sim._proc.pid, signal.SIGCONT)
            try:
                data = os.read(fd, 4096)
            except BlockingIOError:
                data = b""
            now = time.monotonic()
            statuses += [(m.time_ms, now) for m in decoder.feed(data) if isinstance(m, p.Status)]
            time.sleep(max(0.0, start + k * 0.02 - time.monotonic()))
        os.close(fd)
    ticks = _ticks(truth_file)
    offset = _vehicle_to_wall(statuses)
    sent_at = dict(sent)
    early = [
        (r["t"], r["cmd"][0], round(1000 * (sent_at[r["cmd"][0]] - (r["t"] + offset))))
        for r in ticks
        if r["cmd"][0] in sent_at and sent_at[r["cmd"][0]] > r["t"] + offset + 0.02
    ]
    assert not early, f"ticks that applied a command sent after them (t, value, ms): {early[:5]}"


def test_a_command_sent_as_a_stall_ends_is_not_applied_during_it(tmp_path) -> None:
    """The machine stalls the station and scamp-sim together: both stop for 0.3 s, and the
    station sends one command as it wakes, just before scamp-sim runs again. scamp-sim then
    catches up on the ticks it missed; they must hold the command from before the stall,
    since the new one was sent only at its end (presuming it had come at any time since the
    pty was last seen empty applied it up to 0.3 s before it was sent)."""
    truth_file = tmp_path / "truth.jsonl"
    statuses: list[tuple[int, float]] = []
    decoder = p.MessageDecoder()
    with SimProcess("--truth-log", str(truth_file), "--lag", "0", "--delay", "0") as sim:
        assert sim._proc is not None
        fd = os.open(sim.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        seq = p.SeqCounter()
        os.write(fd, seq.frame(p.Arm(True))[1])
        start = time.monotonic()
        for k in range(1, 51):
            os.write(fd, seq.frame(p.MotorCmd((10,) * 6))[1])
            try:
                data = os.read(fd, 4096)
            except BlockingIOError:
                data = b""
            now = time.monotonic()
            statuses += [(m.time_ms, now) for m in decoder.feed(data) if isinstance(m, p.Status)]
            time.sleep(max(0.0, start + k * 0.02 - time.monotonic()))
        os.kill(sim._proc.pid, signal.SIGSTOP)
        time.sleep(0.3)
        os.write(fd, seq.frame(p.MotorCmd((99,) * 6))[1])
        sent_at = time.monotonic()
        os.kill(sim._proc.pid, signal.SIGCONT)
        end = time.monotonic() + 0.3
        while time.monotonic() < end:  # keep feeding the watchdog, and read STATUS
            os.write(fd, seq.frame(p.MotorCmd((99,) * 6))[1])
            time.sleep(0.02)
        os.close(fd)
    ticks = _ticks(truth_file)
    offset = _vehicle_to_wall(statuses)
    first = next(r for r in ticks if r["cmd"][0] == 99)
    early_ms = 1000 * (sent_at - (first["t"] + offset))
    # a tick, and as much again for reading vehicle time off STATUS (presuming it had come
    # at any time since the pty was last seen empty applied it about 150 ms early)
    assert early_ms <= 40, f"applied {early_ms:.0f} ms before it was sent"
    held = [r for r in ticks if sent_at - 0.28 < r["t"] + offset < sent_at - 0.04]
    assert len(held) >= 10 and all(r["cmd"][0] == 10 for r in held)
