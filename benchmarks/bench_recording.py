"""What a session's recording costs: park-yaw-failure in the station's process, in
lockstep, with everything recorded and with the records taken away one by one (session.mcap,
then frames.bin, then the truth log's lines), interleaved round by round in one run.

Prints, for each way, the median over the rounds of the wall seconds engaged less those
held for plans (the station's and the vehicle's own work, which is one process's CPU
here), and the difference from the way before it. The records are taken away by replacing
their writers with nothing (a measurement, not an option a session has): the session flies
the same either way, lockstep and the same seed.

    python3 benchmarks/bench_recording.py --rounds 3
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import tempfile
from importlib import resources
from pathlib import Path

import firmware_sim.truth_log as truth_log
import station.runtime.frame_log as frame_log
from station.runtime.lockstep import lockstep_loop_factory
from station.session.records.view import SessionView
from station.session.runner import SessionRunner
from station.session.spec.config import load

WAYS = ("everything", "no session.mcap", "no mcap, no frames.bin", "no mcap, frames, truth")
SESSION = "park-yaw-failure"


def fly(way: str, out: Path) -> tuple[float, bool]:
    """One session the way asked: (engaged wall s less held, passed)."""
    write_frame, write_truth = frame_log.FrameLog.write, truth_log.TruthLog.write
    if way in WAYS[2:]:
        frame_log.FrameLog.write = lambda *a, **k: None  # type: ignore[method-assign]
    if way == WAYS[3]:
        truth_log.TruthLog.write = lambda *a, **k: None  # type: ignore[method-assign]
    try:
        path = Path(str(resources.files("station") / "bundled" / "sessions" / f"{SESSION}.toml"))
        runner = SessionRunner(
            load(path), None, out, view=SessionView(SESSION, quiet=True), plot=False,
            record=way == WAYS[0],
        )  # fmt: skip
        with asyncio.Runner(loop_factory=lockstep_loop_factory) as run:
            result = run.run(runner.run())
    finally:
        frame_log.FrameLog.write = write_frame  # type: ignore[method-assign]
        truth_log.TruthLog.write = write_truth  # type: ignore[method-assign]
    clock = json.loads((result.folder / "summary.json").read_text())["clock"]
    return clock["wall_engaged_s"] - clock["wall_held_for_planning_s"], result.passed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    seconds: dict[str, list[float]] = {way: [] for way in WAYS}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for way in WAYS:
                s, passed = fly(way, Path(tmp) / f"{r}-{WAYS.index(way)}")
                if not passed:
                    print(f"{SESSION} did not pass the way '{way}'", file=sys.stderr)
                    return 1
                seconds[way].append(s)
    print(f"{SESSION}, in-process lockstep, {args.rounds} rounds (median engaged s less held):")
    before = None
    for way in WAYS:
        median = statistics.median(seconds[way])
        saved = "" if before is None else f"  ({median - before:+.2f} s)"
        print(f"  {way:28s} {median:5.2f} s{saved}")
        before = median
    return 0


if __name__ == "__main__":
    sys.exit(main())
