"""What signing costs a frame, on each side: sending a MOTOR_CMD (the station's stream) and
receiving a STATUS (the station) or a MOTOR_CMD (the vehicle), signed against unsigned, in
the same run; and what the 4-byte tag costs the line.

    python3 benchmarks/bench_signing.py [--frames N]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import protocol as p
from benchmarks.machine import describe
from protocol.framing import Direction
from protocol.vehicle import DEFAULT_BAUD, line_rate_bytes_per_s


def per_frame_us(work: Callable[[], None], n: int) -> float:
    t0 = time.perf_counter()
    work()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20000)
    n = ap.parse_args().frames
    session = p.session_key(bytes(range(32)), bytes(8), bytes(range(8)))
    command = p.MotorCmd((20, -20, 5, -5, 0, 0))
    payload = command.pack()

    def send_unsigned() -> None:
        seq = p.SeqCounter()
        for _ in range(n):
            seq.frame(command)

    def send_signed() -> None:
        seq = p.SeqCounter()
        sender = p.SignedSender(session, Direction.STATION_TO_VEHICLE)
        for _ in range(n):
            sender.sign(seq.take(), p.MsgType.MOTOR_CMD, payload)

    plain = b"".join(p.MotorCmd((i % 100, 0, 0, 0, 0, 0)).to_frame(i & 0xFF) for i in range(n))
    sender = p.SignedSender(session, Direction.STATION_TO_VEHICLE)
    signed = b"".join(
        sender.sign(i & 0xFF, p.MsgType.MOTOR_CMD, p.MotorCmd((i % 100, 0, 0, 0, 0, 0)).pack())
        for i in range(n)
    )

    def receive_unsigned() -> None:
        for frame in p.Decoder().feed(plain):
            p.decode(frame)

    def receive_signed() -> None:
        receiver = p.SignedReceiver(session, Direction.STATION_TO_VEHICLE)
        for frame in p.Decoder().feed(signed):
            verified = receiver.accept(frame)
            assert verified is not None
            p.decode(verified.frame)

    print(f"machine: {describe()}")
    for what, unsigned, signed_work in (
        ("send a MOTOR_CMD", send_unsigned, send_signed),
        ("receive and decode a MOTOR_CMD", receive_unsigned, receive_signed),
    ):
        a, b = per_frame_us(unsigned, n), per_frame_us(signed_work, n)
        print(f"{what}: {a:.1f} us unsigned, {b:.1f} us signed ({b - a:+.1f} us, x{b / a:.2f})")
    line = line_rate_bytes_per_s(DEFAULT_BAUD)
    for name, size, rate in (("MOTOR_CMD", 6, 50), ("STATUS", 18, 20), ("POSE", 24, 10)):
        unsigned_bps = (p.OVERHEAD + size) * rate
        signed_bps = unsigned_bps + p.TAG_BYTES * rate
        print(
            f"line, {name} at {rate} Hz: {unsigned_bps} bytes/s unsigned, {signed_bps} signed, of "
            f"{line:.0f} at {DEFAULT_BAUD} baud"
        )


if __name__ == "__main__":
    main()
