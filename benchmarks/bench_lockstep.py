"""Lockstep speed: vehicle seconds per wall second for each bundled session, run as a user
runs it (`scamp-station run NAME`, lockstep), both ways side by side in one run: the
embedded vehicle in the station's process (`sim://`, the default) and scamp-sim in its own
process on a pty (`--sim-pty`, the old path); and where the wall time goes.

Each session's wall time splits into: starting up (the station, scamp-sim and the planning
worker) and writing the folder at the end (the plot); and, while engaged, waiting for the
vehicle to answer grants (its firmware loop and the pty round trip), waiting for held
planning, and the station's own work. Beside them, in the same run, the bare pty round
trip of this machine: a lockstep session needs one per grant, so grants x round trip is the
floor of its engaged time here.

Goals (issue 23): one session (park-yaw-failure) in 2.0 s of wall time in all; the demo's
four sessions in 6 s or less.

    python3 benchmarks/bench_lockstep.py [--runs N] [--sessions NAME ...]
"""

from __future__ import annotations

import argparse
import json
import os
import pty
import statistics
import subprocess
import sys
import tempfile
import time
import tty
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.machine import describe
from station.commands.run import DEMO_SESSIONS


def pty_round_trip_us(n: int = 2000) -> float:
    """Median microseconds for 11 bytes to go through a pty and back (an echo process on
    the far end): what one grant costs on the wire, with no work on either side."""
    master, slave = pty.openpty()
    tty.setraw(slave)
    echo = os.fork()
    if echo == 0:  # pragma: no cover - the child
        while True:
            os.write(master, os.read(master, 100))
    times = []
    try:
        for _ in range(n):
            t = time.perf_counter()
            os.write(slave, b"x" * 11)
            got = 0
            while got < 11:
                got += len(os.read(slave, 100))
            times.append(time.perf_counter() - t)
    finally:
        os.kill(echo, 9)
        os.waitpid(echo, 0)
    return 1e6 * statistics.median(times)


WAYS = {"in-process": (), "pty": ("--sim-pty",)}


def run_once(name: str, out: Path, way: str = "in-process") -> dict[str, float]:
    started = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "station", "run", name, "--out", str(out), *WAYS[way]],
        capture_output=True,
        text=True,
        timeout=600,
    )
    wall = time.perf_counter() - started
    folder = Path(
        next(ln for ln in proc.stdout.splitlines() if ln.startswith("session folder")).split(
            ": ", 1
        )[1]
    )
    summary = json.loads((folder / "summary.json").read_text())
    clock = summary["clock"]
    return {
        "passed": float(bool(summary.get("passed"))),
        "vehicle_s": float(summary["vehicle"]["vehicle_time_s"]),
        "wall_s": wall,
        "engaged_s": clock["wall_engaged_s"],
        "vehicle_wait_s": clock["wall_waiting_for_vehicle_s"],
        "planning_wait_s": clock["wall_held_for_planning_s"],
        "grants": float(clock["grants"]),
    }


def _row(name: str, way: str, runs: list[dict[str, float]], rt: float) -> None:
    def med(key: str) -> float:
        return statistics.median(r[key] for r in runs)

    wall, engaged = med("wall_s"), med("engaged_s")
    vehicle_wait, planning = med("vehicle_wait_s"), med("planning_wait_s")
    station = engaged - vehicle_wait - planning
    grants = med("grants")
    floor = grants * rt / 1e6 if way == "pty" else 0.0
    print(
        f"{name:18} {way:10} {med('vehicle_s'):9.1f} {wall:7.2f} "
        f"{min(r['wall_s'] for r in runs):6.2f} {med('vehicle_s') / wall:7.1f} "
        f"{wall - engaged:11.2f} {vehicle_wait:7.2f} {planning:8.2f} {station:7.2f} "
        f"{grants:6.0f} {floor:7.2f}  "
        f"{sum(int(r['passed']) for r in runs)}/{len(runs)}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs of each session (median shown)")
    ap.add_argument("--sessions", nargs="*", default=list(DEMO_SESSIONS))
    args = ap.parse_args()
    print(f"machine: {describe()}")
    rt = pty_round_trip_us()
    print(f"pty round trip (11 bytes there and back, median): {rt:.0f} us")
    header = (
        f"{'session':18} {'way':10} {'vehicle s':>9} {'wall s':>7} {'best':>6} {'x real':>7} "
        f"{'startup+end':>11} {'vehicle':>7} {'planning':>8} {'station':>7} {'grants':>6} "
        f"{'floor s':>7}  passed"
    )
    print(header)
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.sessions:
            by_way: dict[str, list[dict[str, float]]] = {way: [] for way in WAYS}
            for k in range(args.runs):  # the two ways in turn, so that both see the machine
                for way in WAYS:
                    by_way[way].append(run_once(name, Path(tmp) / f"{name}-{way}-{k}", way))
            walls = {w: statistics.median(r["wall_s"] for r in runs) for w, runs in by_way.items()}
            for way, runs in by_way.items():
                _row(name, way, runs, rt)
            print(f"{'':18} in-process is x{walls['pty'] / walls['in-process']:.2f} the pty's pace")

    started = time.perf_counter()
    demo = subprocess.run(
        [sys.executable, "-m", "station", "demo", "--out", tempfile.mkdtemp()],
        capture_output=True,
        text=True,
        timeout=900,
    )
    verdict = next(ln for ln in demo.stdout.splitlines() if ln.startswith("demo: "))
    print(f"demo (four sessions, two at a time): {time.perf_counter() - started:.1f} s, {verdict}")


if __name__ == "__main__":
    main()
