"""Command-stream jitter, measured on the vehicle side of the pty, at time scale 1.

The station's CommandStreamer sends MOTOR_CMD on absolute deadlines through its asyncio link;
a plain reader on the other end of a pty timestamps every frame as it arrives and reports
the p50/p99/max deviation of the arrival intervals from the period, at 50 Hz and at the
highest rate the link allows (baud/10 divided by the 13-byte frame, less headroom).

Goals: p99 under 2 ms at 50 Hz; the maximum rate within 5% of baud/10 / frame size.

Beside each run a stall witness (benchmarks/machine.py) notes when the machine stopped the
processes on it; the frames late by more than 2 ms beyond those stalls are the stream's own.

    python3 benchmarks/bench_stream.py [--seconds S]
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import os
import pty
import sys
import tempfile
import time
import tty
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

import protocol as p
from benchmarks.machine import (
    StallWitness,
    covered_s,
    describe,
    format_lateness,
    wakeup_lateness_ms,
)
from station.runtime import frame_log
from station.runtime.frame_log import FrameLog
from station.runtime.link import VehicleLink
from station.runtime.streamer import MOTOR_CMD_FRAME, SPIN_S, CommandStreamer, max_stream_rate


def vehicle_side(master: int, stop: Any, out: Any) -> None:
    """A stand-in vehicle in its own process: answers HELLO, sends STATUS at 10 Hz, and
    timestamps every MOTOR_CMD as it arrives (sent back through `out` at the end). It polls
    the pty, never sleeps, so that its own wake-ups stay out of the figure."""
    arrivals: list[float] = []
    decoder = p.Decoder()
    seq = p.SeqCounter()
    os.set_blocking(master, False)
    next_status = time.time()
    t0 = time.time()
    import select

    while not stop.is_set():
        os.sched_yield()  # as scamp-sim polls: a CPU it shares with the station is given up
        ready, _, _ = select.select([master], [], [], 0)  # poll: exact timestamps
        now = time.time()  # the station's frame log stamps its writes on this clock
        if ready:
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                data = b""
            for frame in decoder.feed(data):
                if frame.type == p.MsgType.MOTOR_CMD:
                    arrivals.append(now)
                elif frame.type == p.MsgType.HELLO:
                    os.write(master, seq.frame(p.HelloAck(flags=0, firmware_id="BENCH"))[1])
        if now >= next_status:
            next_status += 0.1
            ms = int((now - t0) * 1000)
            os.write(master, seq.frame(p.Status(time_ms=ms, mode=p.Mode.ARMED))[1])
    out.send(arrivals)


async def stream_for(path: str, rate: float, seconds: float, log: Path) -> CommandStreamer:
    link = VehicleLink(path, 9600, FrameLog(log))
    await link.open()
    await link.handshake()
    await asyncio.sleep(0.3)  # a few STATUS to sync the clock
    streamer = CommandStreamer(link, rate)
    streamer.hand(lambda t: (10, -10, 0, 0, 0, 0))
    task = asyncio.create_task(streamer.run())
    await asyncio.sleep(seconds)
    streamer.stop()
    await task
    await link.close(zero_motors=False)
    return streamer


def measure(rate: float, seconds: float) -> dict[str, float]:
    master, slave = pty.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    ctx = mp.get_context("fork")
    stop = ctx.Event()
    receive, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=vehicle_side, args=(master, stop, send), daemon=True)
    proc.start()
    witness = StallWitness(seconds + 2.0)
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "frames.bin"
        streamer = asyncio.run(stream_for(path, rate, seconds, log))
        written = [
            f.wall
            for f in frame_log.read(log).frames
            if f.direction == "tx" and isinstance(f.message, p.MotorCmd)
        ]
    stop.set()
    arrivals = receive.recv()
    proc.join(5)
    os.close(master)
    os.close(slave)
    # the pty's own share: from the station's write to the vehicle side's read (the kernel
    # hands pty bytes over in a worker thread of its own, which a virtual CPU can hold up)
    n = min(len(written), len(arrivals))
    delivery = (np.array(arrivals[:n]) - np.array(written[:n])) * 1000
    a = np.array(arrivals[5:])
    dev = np.abs(np.diff(a) - 1.0 / rate) * 1000
    # against the schedule itself: each arrival's offset from its slot on the best grid
    # (a late frame counts once here, twice in the intervals)
    slot = np.round((a - a[0]) * rate)
    offset = a - slot / rate
    sched = np.abs(offset - np.median(offset)) * 1000
    # the frames off schedule by more than 2 ms, less what a stall of the whole machine that
    # the witness saw explains (its gaps are on the monotonic clock, the arrivals on time())
    to_time = time.time() - time.monotonic()
    gaps = [(a0 + to_time, b0 + to_time) for a0, b0 in witness.gaps()]
    late = (offset - np.median(offset)) * 1000
    own = [
        x - 1000 * covered_s(t - x / 1000, t, gaps) for t, x in zip(a, late, strict=True) if x > 2
    ]
    # slots with no frame at all: the station woke too late to send it in time; one the
    # witness saw a stall of over 2 ms within a period of is the machine's
    grid = a[0] + np.median(offset - offset[0])
    missing = sorted(set(range(int(slot[-1]) + 1)) - {int(k) for k in slot})
    period = 1.0 / rate
    missing_own = sum(
        covered_s(grid + k * period - period, grid + k * period + period, gaps) < 0.002
        for k in missing
    )
    return {
        "sched_p99": float(np.percentile(sched, 99)),
        "rate": len(a) / (a[-1] - a[0]) if len(a) > 1 else 0.0,
        "p50": float(np.median(dev)),
        "p99": float(np.percentile(dev, 99)),
        "max": float(dev.max()),
        "n": len(dev),
        "station_p99": streamer.jitter_ms()["p99"],
        "delivery_p50": float(np.median(delivery)),
        "delivery_p99": float(np.percentile(delivery, 99)),
        "frames": len(a),
        "late": int(np.sum(late > 2)),
        "own_late": sum(x > 2 for x in own),
        "stalled_ms": 1000 * sum(b0 - a0 for a0, b0 in gaps),
        "missing": len(missing),
        "missing_own": missing_own,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    print(f"machine: {describe()}")
    limit = 9600 / 10 / MOTOR_CMD_FRAME
    top = max_stream_rate(9600)
    for label, rate in (("50 Hz", 50.0), (f"link maximum {top:.1f} Hz", top)):
        r = measure(rate, args.seconds)
        print(
            f"{label:>24}: achieved {r['rate']:.2f} Hz, arrival jitter p50 {r['p50']:.3f} ms, "
            f"p99 {r['p99']:.3f} ms, max {r['max']:.3f} ms over {r['n']} intervals; "
            f"off schedule p99 {r['sched_p99']:.3f} ms "
            f"(station-side p99 {r['station_p99']:.3f} ms; pty delivery p50 "
            f"{r['delivery_p50']:.3f} ms, p99 {r['delivery_p99']:.3f} ms)"
        )
        print(
            f"{'':>24}  late by > 2 ms: {r['late']} of {r['frames']} frames; {r['own_late']} still "
            f"late by > 2 ms once the machine stalls a witness process saw "
            f"({r['stalled_ms']:.0f} ms in all) are taken out; slots with no frame (the "
            f"station woke too late to send it): {r['missing']}, {r['missing_own']} of them "
            f"with no stall within a period"
        )
    floor = wakeup_lateness_ms(args.seconds / 2, 0.02, SPIN_S)
    print(
        f"machine floor, a bare 50 Hz loop polling the last {SPIN_S * 1000:g} ms as the "
        f"station does: {format_lateness(floor)} deadlines"
    )
    print(
        f"maximum rate {top:.2f} Hz = {100 * top / limit:.1f}% of baud/10/frame = {limit:.2f} Hz "
        f"(goal within 5%: {'met' if top >= 0.95 * limit else 'NOT met'})"
    )


if __name__ == "__main__":
    main()
