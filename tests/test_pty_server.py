"""The emulator's pty loop: bytes it could only read late (it was stalled) reach the firmware
tick by tick, as they are estimated to have arrived, not all at the first late tick."""

from firmware_sim.pty_server import LateBytes


def test_late_bytes_are_handed_over_as_their_estimated_arrival_passes() -> None:
    late = LateBytes(bytes(range(100)), since=10.0, read_at=11.0)
    assert late.due(9.0) == b""  # nothing had come before the pty was last seen empty
    assert late.due(10.25) == bytes(range(25))
    assert late.due(10.25) == b""  # handed over once
    assert late.due(10.5) == bytes(range(25, 50))
    assert not late.done
    assert late.due(12.0) == bytes(range(50, 100))  # all of it once it was read
    assert late.done


def test_bytes_read_at_once_are_all_due() -> None:
    late = LateBytes(b"abc", since=5.0, read_at=5.0)
    assert late.due(4.0) == b"abc"


def test_a_stalled_emulator_applies_no_command_before_it_was_sent(tmp_path) -> None:
    """scamp-sim is stopped for 0.2 s (SIGSTOP, as a loaded machine stalls it) while a
    station streams a ramp of MOTOR_CMDs at 50 Hz. When it runs again it catches up on the
    ticks it missed; each of them must apply a command sent before that tick's own time,
    not one that came after it (as reading everything at the first late tick would)."""
    import json
    import os
    import signal
    import time

    import protocol as p
    from station.sim_process import SimProcess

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
    ticks = [json.loads(line) for line in truth_file.read_text().splitlines()[1:]]
    # vehicle time -> wall: the least delayed STATUS gives the offset (it is stamped, then sent)
    offset = min(wall - ms / 1000 for ms, wall in statuses) - 25 / 960  # less its line time
    sent_at = dict(sent)
    early = [
        (r["t"], r["cmd"][0], round(1000 * (sent_at[r["cmd"][0]] - (r["t"] + offset))))
        for r in ticks
        if r["cmd"][0] in sent_at and sent_at[r["cmd"][0]] > r["t"] + offset + 0.02
    ]
    assert not early, f"ticks that applied a command sent after them (t, value, ms): {early[:5]}"
