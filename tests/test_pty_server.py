"""The emulator's pty loop: what the station writes reaches the firmware as it was written,
also when the machine stalls scamp-sim (SIGSTOP here): not all at the first late tick, and
never before the station can have sent it."""

import contextlib
import json
import os
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

import protocol as p
from firmware_sim.pty_reader import WriterPace, presumed_writes
from station.runtime.sim_process import SimProcess
from tests.processes import resume, stop


def _frame(value: int, seq: int = 0) -> bytes:
    return p.MotorCmd((value,) * 6).to_frame(seq)


def test_one_read_of_one_frame_was_written_just_before_it() -> None:
    frame = _frame(5)
    assert presumed_writes(frame, read_at=11.0, since=10.0, rate=650.0) == [(11.0, frame)]


def test_frames_read_at_once_were_written_at_the_writers_pace() -> None:
    # the reader was held up while the station wrote three frames, 13 bytes each, at
    # 650 bytes/s (50 Hz): the last just before the read, each earlier one 20 ms earlier
    frames = [_frame(v, s) for s, v in enumerate((1, 2, 3))]
    pieces = presumed_writes(b"".join(frames), read_at=11.0, since=10.0, rate=650.0)
    assert [data for _, data in pieces] == frames
    assert [t for t, _ in pieces] == pytest.approx([10.96, 10.98, 11.0])


def test_no_write_is_presumed_before_the_reader_last_looked() -> None:
    frames = b"".join(_frame(v, s) for s, v in enumerate(range(10)))
    pieces = presumed_writes(frames, read_at=11.0, since=10.95, rate=650.0)
    assert min(t for t, _ in pieces) == 10.95 and pieces[-1][0] == 11.0


def test_the_writers_pace_is_bounded_by_the_line() -> None:
    pace = WriterPace(line_rate=960.0)
    assert pace.rate() == 960.0  # nothing seen yet: as fast as the line
    for k in range(10):
        pace.add(0.02 * k, 13)  # a MOTOR_CMD every 20 ms
    assert pace.rate() == pytest.approx(650.0)
    for k in range(40):
        pace.add(1.0 + 0.001 * k, 50)  # a burst faster than the line
    assert pace.rate() == 960.0


class _BareStation:
    """Writes frames straight to scamp-sim's pty and keeps each STATUS with the wall time it
    was read: the tests time what scamp-sim did against what they wrote."""

    def __init__(self, port: str) -> None:
        self.fd = os.open(port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        self.seq = p.SeqCounter()
        self.decoder = p.MessageDecoder()
        self.statuses: list[tuple[int, float]] = []  # (time_ms, wall time read)

    def send(self, message: p.Message) -> float:
        os.write(self.fd, self.seq.frame(message)[1])
        return time.monotonic()

    def read(self) -> None:
        try:
            data = os.read(self.fd, 4096)
        except BlockingIOError:
            return
        now = time.monotonic()
        self.statuses += [
            (m.time_ms, now) for m in self.decoder.feed(data) if isinstance(m, p.Status)
        ]

    def close(self) -> None:
        os.close(self.fd)


@contextlib.contextmanager
def _armed_sim(truth_file) -> Iterator[tuple[int, _BareStation]]:
    """scamp-sim (no lag, no delay, its truth log in truth_file) and a bare station on its
    pty that has armed it: (scamp-sim's pid, the station)."""
    with SimProcess("--truth-log", str(truth_file), "--lag", "0", "--delay", "0") as sim:
        assert sim._proc is not None
        station = _BareStation(sim.port)
        station.send(p.Arm(True))
        try:
            yield sim._proc.pid, station
        finally:
            station.close()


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
    with _armed_sim(truth_file) as (pid, station):
        start = time.monotonic()
        for k in range(1, 101):
            value = k % 100 + 1
            sent.append((value, station.send(p.MotorCmd((value,) * 6))))
            if k == 50:
                stop(pid)
            if k == 60:
                resume(pid)
            station.read()
            time.sleep(max(0.0, start + k * 0.02 - time.monotonic()))
    ticks = _ticks(truth_file)
    offset = _vehicle_to_wall(station.statuses)
    sent_at = dict(sent)
    # scamp-sim presumes the commands it finds after the stall were written at the station's
    # pace: as far as this loop wrote them off its own schedule, they may be placed early
    off_schedule = max(abs(t - (start + 0.02 * k)) for k, (_, t) in enumerate(sent))
    slack = 0.02 + off_schedule  # a tick, and that
    early = [
        (r["t"], r["cmd"][0], round(1000 * (sent_at[r["cmd"][0]] - (r["t"] + offset))))
        for r in ticks
        if r["cmd"][0] in sent_at and sent_at[r["cmd"][0]] > r["t"] + offset + slack
    ]
    assert not early, f"ticks that applied a command sent after them (t, value, ms): {early[:5]}"


def test_a_command_sent_as_a_stall_ends_is_not_applied_during_it(tmp_path) -> None:
    """The machine stalls the station and scamp-sim together: both stop for 0.3 s, and the
    station sends one command as it wakes, just before scamp-sim runs again. scamp-sim then
    catches up on the ticks it missed; they must hold the command from before the stall,
    since the new one was sent only at its end (presuming it had come at any time since the
    pty was last seen empty applied it up to 0.3 s before it was sent)."""
    truth_file = tmp_path / "truth.jsonl"
    with _armed_sim(truth_file) as (pid, station):
        start = time.monotonic()
        for k in range(1, 51):
            station.send(p.MotorCmd((10,) * 6))
            station.read()
            time.sleep(max(0.0, start + k * 0.02 - time.monotonic()))
        stop(pid)
        time.sleep(0.3)
        sent_at = station.send(p.MotorCmd((99,) * 6))
        resume(pid)
        end = time.monotonic() + 0.3
        while time.monotonic() < end:  # keep feeding the watchdog
            station.send(p.MotorCmd((99,) * 6))
            time.sleep(0.02)
    ticks = _ticks(truth_file)
    offset = _vehicle_to_wall(station.statuses)
    first = next(r for r in ticks if r["cmd"][0] == 99)
    early_ms = 1000 * (sent_at - (first["t"] + offset))
    # a tick, and as much again for reading vehicle time off STATUS (presuming it had come
    # at any time since the pty was last seen empty applied it about 150 ms early)
    assert early_ms <= 40, f"applied {early_ms:.0f} ms before it was sent"
    held = [r for r in ticks if sent_at - 0.28 < r["t"] + offset < sent_at - 0.04]
    assert len(held) >= 10 and all(r["cmd"][0] == 10 for r in held)


def test_the_reader_stamps_bytes_when_they_come_not_when_the_loop_takes_them() -> None:
    import pty
    import tty

    from firmware_sim.pty_reader import PtyReader

    master, slave = pty.openpty()
    tty.setraw(slave)
    reader = PtyReader(master, line_rate=960.0)
    reader.start()
    try:
        frame = _frame(7)
        written = time.monotonic()
        os.write(slave, frame)
        time.sleep(0.3)  # the firmware loop, stalled
        taken = time.monotonic()
        pieces = reader.arrived(by=taken)
        assert [data for _, data in pieces] == [frame]
        assert pieces[0][0] - written < 0.1 < taken - pieces[0][0]
        assert reader.arrived(by=taken) == []  # given once
    finally:
        reader.stop()
        reader.join(timeout=1.0)
        os.close(master)
        os.close(slave)


def test_a_stall_shows_in_the_summary_as_late_ticks_at_its_moment(tmp_path) -> None:
    """scamp-sim stopped for 0.2 s: its summary names the ticks the stall made late, with
    the wall time of their deadlines (so that a late tick can be set beside a stall another
    process saw) and their vehicle time."""
    summary_file = tmp_path / "summary.json"
    with SimProcess("--summary-json", str(summary_file)) as sim:
        assert sim._proc is not None
        station = _BareStation(sim.port)
        station.send(p.Arm(True))
        for _ in range(10):
            station.send(p.MotorCmd((10,) * 6))
            station.read()
            time.sleep(0.02)
        stop(sim._proc.pid)
        stopped = time.monotonic()
        time.sleep(0.2)
        resumed = time.monotonic()
        resume(sim._proc.pid)
        time.sleep(0.2)
        station.close()
    late = json.loads(summary_file.read_text())["late_ticks"]
    in_stall = [t for t in late if stopped - 0.02 <= t["monotonic_s"] <= resumed]
    assert in_stall, f"no late tick during the stall in {late[:5]}"
    # the latest is the first tick due once the stall began: it ran only when scamp-sim ran
    # again
    first = max(in_stall, key=lambda t: t["late_ms"])
    assert first["monotonic_s"] <= stopped + 0.021
    assert first["late_ms"] >= 1000 * (resumed - first["monotonic_s"]) - 1
    # vehicle time runs with the wall clock at time scale 1
    offsets = [t["vehicle_s"] - t["monotonic_s"] for t in in_stall]
    assert max(offsets) - min(offsets) < 0.002, offsets


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_a_disarmed_vehicle_at_time_scale_1_does_not_poll_the_whole_tick() -> None:
    """Waiting for its station (or for one to engage its lockstep), scamp-sim polls the last
    6 ms of each 20 ms tick, not all of it: 30% of a core at most, where it was a whole core
    (a loaded machine gives it less, never more)."""
    with SimProcess("--lockstep") as sim:
        pid = sim._proc.pid
        time.sleep(0.5)
        before, started = _cpu_seconds(pid), time.monotonic()
        time.sleep(3.0)
        share = (_cpu_seconds(pid) - before) / (time.monotonic() - started)
    assert share < 0.5, f"{share:.0%} of a core"
