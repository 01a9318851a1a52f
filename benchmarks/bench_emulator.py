"""Emulator speed: how many times faster than real time the firmware loop runs on the virtual
clock with all six props active, and the jitter of its tick on a pty at time scale 1.

Goals: over 500x real time on the virtual clock; p99 tick jitter under 2 ms.

Beside each jitter run a stall witness (benchmarks/machine.py) notes when the machine stopped
the processes on it; the ticks late by more than 2 ms beyond those stalls are the program's
own. With --pin, scamp-sim and the witness share one CPU, so that the witness sees its stalls.

    python3 benchmarks/bench_emulator.py [--vehicle-seconds S] [--pty-seconds S]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import contextlib

import protocol as p
from benchmarks.machine import (
    StallWitness,
    describe,
    format_lateness,
    own_lateness_ms,
    wakeup_lateness_ms,
)
from firmware_sim import Emulator, EmulatorConfig
from firmware_sim.body import BodyModel
from station.runtime.lifetime import end_with_parent


def virtual_speed(vehicle_seconds: float, body: str | None = None) -> float:
    """Real-time factor of the firmware loop with a 50 Hz MOTOR_CMD stream on all six props
    (with `body`, the vehicle as that body in water, scamp-sim --body)."""
    emu = Emulator(EmulatorConfig(body=BodyModel.load(body) if body else None))
    seq = p.SeqCounter()
    emu.receive(seq.frame(p.Arm(True))[1])
    emu.receive(seq.frame(p.SetRate(p.MsgType.POSE, 100))[1])
    n = round(vehicle_seconds * 50)
    frames = [
        seq.frame(p.MotorCmd(tuple(round(60 * math.sin(0.05 * k + i)) for i in range(6))))[1]
        for k in range(n)
    ]
    t0 = time.perf_counter()
    for k in range(n):
        emu.receive(frames[k])
        emu.run_until((k + 1) / 50)
        emu.take_output()
    wall = time.perf_counter() - t0
    assert emu.mode is p.Mode.ARMED, "the stream should have kept the watchdog fed"
    return vehicle_seconds / wall


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a running process, from /proc (Linux)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pty_jitter(seconds: float, spin_ms: float | None, pin: bool = False) -> dict[str, float]:
    """Tick lateness of scamp-sim (its own process) at time scale 1 while this process
    streams MOTOR_CMD at 50 Hz into its pty, as a station would; the share of one core
    scamp-sim used meanwhile; and how many ticks were late by more than 2 ms, of them
    beyond what a stall of the whole machine, seen by a witness process, explains. With
    `pin`, scamp-sim and the witness run on the last CPU alone and this process on the
    others, so that the witness sees the stalls of scamp-sim's own CPU."""
    spin = [] if spin_ms is None else ["--spin-ms", str(spin_ms)]
    cpu = (os.cpu_count() or 1) - 1
    taskset = ["taskset", "-c", str(cpu)] if pin else []
    mine = os.sched_getaffinity(0)
    if pin:
        os.sched_setaffinity(0, set(range(cpu)) or {cpu})
    try:
        return _pty_jitter(seconds, spin, taskset, cpu if pin else None)
    finally:
        os.sched_setaffinity(0, mine)


def _pty_jitter(
    seconds: float, spin: list[str], taskset: list[str], cpu: int | None
) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        summary = Path(tmp) / "summary.json"
        proc = subprocess.Popen(
            [*taskset, sys.executable, "-m", "firmware_sim", "--summary-json", str(summary), *spin],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            preexec_fn=end_with_parent,  # a benchmark that dies leaves no vehicle spinning
        )
        try:
            assert proc.stdout is not None
            path = proc.stdout.readline().split("pty: ", 1)[1].strip()
            fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            seq = p.SeqCounter()
            os.write(fd, seq.frame(p.Arm(True))[1])
            witness = StallWitness(seconds + 0.5, cpu)
            start = time.monotonic()
            cpu_start = cpu_seconds(proc.pid)
            k = 0
            while time.monotonic() - start < seconds:
                os.write(fd, seq.frame(p.MotorCmd((30, -30, 20, 20, -10, 10)))[1])
                with contextlib.suppress(BlockingIOError):
                    os.read(fd, 4096)
                k += 1
                time.sleep(max(0.0, start + k / 50 - time.monotonic()))
            cpu = (cpu_seconds(proc.pid) - cpu_start) / (time.monotonic() - start)
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
        os.close(fd)
        out = json.loads(summary.read_text())
        gaps = witness.gaps()
        late = [t for t in out["late_ticks"] if t["late_ms"] > 2]
        own = [x for x in own_lateness_ms(late, gaps) if x > 2]
        return {
            **out["tick_jitter_ms"],
            "cpu": cpu,
            "late": len(late),
            "own_late": len(own),
            "stalls": len(gaps),
            "stalled_ms": 1000 * sum(b - a for a, b in gaps),
        }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle-seconds", type=float, default=600.0)
    ap.add_argument("--pty-seconds", type=float, default=20.0)
    ap.add_argument(
        "--spin-ms", type=float, default=None, help="passed to scamp-sim (default: its own)"
    )
    ap.add_argument("--runs", type=int, default=3, help="jitter runs (the VM varies a lot)")
    ap.add_argument(
        "--pin",
        action="store_true",
        help="run scamp-sim and the stall witness on the last CPU alone (taskset), so that "
        "the witness sees that CPU's own stalls; by default nothing is pinned, as users run it",
    )
    args = ap.parse_args()
    print(f"machine: {describe()}")
    for body in (None, "scamp"):  # the kinematic vehicle and the body in water, side by side
        factor = virtual_speed(args.vehicle_seconds, body)
        what = "kinematics" if body is None else f"--body {body}"
        print(
            f"virtual clock, six props, 50 Hz tick, {what}: {factor:,.0f}x real time "
            f"({factor * 50:,.0f} ticks/s; goal > 500x: {'met' if factor > 500 else 'NOT met'})"
        )
    spin = "default" if args.spin_ms is None else f"{args.spin_ms:g} ms"
    spin += ", pinned to the last CPU with its witness" if args.pin else ""
    p99s = []
    for run in range(1, args.runs + 1):
        j = pty_jitter(args.pty_seconds, args.spin_ms, args.pin)
        p99s.append(j["p99"])
        print(
            f"pty tick jitter at time scale 1, spin {spin}, run {run}, over {j['n']} ticks: "
            f"p50 {j['p50']:.3f} ms, p99 {j['p99']:.3f} ms, max {j['max']:.3f} ms "
            f"(scamp-sim used {100 * j['cpu']:.0f}% of a core)"
        )
        print(
            f"  late by > 2 ms: {j['late']} ticks; of them {j['own_late']} still late by > 2 ms "
            f"once the machine stalls a witness process saw are taken out "
            f"({j['stalls']} stalls, {j['stalled_ms']:.0f} ms in all): the program's own p99 "
            f"{'<' if j['own_late'] < 0.01 * j['n'] else '>='} 2 ms"
        )
    for label, poll in (("sleeping, polling the last 6 ms", 0.006), ("polling all the time", 0.02)):
        floor = wakeup_lateness_ms(args.pty_seconds / 2, 0.02, poll)
        print(f"machine floor, a bare 50 Hz loop {label}: {format_lateness(floor)} deadlines")
    met = sum(x < 2 for x in p99s)
    print(
        f"p99 < 2 ms in {met} of {len(p99s)} runs (goal p99 < 2 ms: "
        f"{'met' if met == len(p99s) else 'NOT met'})"
    )


if __name__ == "__main__":
    main()
