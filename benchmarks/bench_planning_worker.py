"""The planning worker's start: forked from the station (the default on Linux) against
spawned (as before), in the same run. Each round starts a pool the way a session does
(`new_planning_pool`, after importing what `scamp-station` imports), waits until the
worker has run one task, and shuts it down; it prints the wall seconds to a ready worker
and the worker's CPU seconds up to then (its start-up, what every session paid before its
first plan).

    python3 benchmarks/bench_planning_worker.py [--rounds N]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.machine import describe


def worker_cpu_s() -> float:
    """In the worker: its own CPU seconds so far."""
    used = resource.getrusage(resource.RUSAGE_SELF)
    return used.ru_utime + used.ru_stime


def one_start(method: str) -> tuple[float, float]:
    from station.session.control import planning_pool

    chosen = planning_pool.start_method
    planning_pool.start_method = lambda: method  # type: ignore[assignment]
    try:
        started = time.perf_counter()
        pool = planning_pool.new_planning_pool()
        cpu = pool.submit(worker_cpu_s).result()
        ready = time.perf_counter() - started
        pool.shutdown()
    finally:
        planning_pool.start_method = chosen  # type: ignore[assignment]
    return ready, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    import station.commands.main  # noqa: F401  what the station has imported by then

    print(describe())
    figures: dict[str, list[tuple[float, float]]] = {"spawn": [], "fork": []}
    for _ in range(args.rounds):  # interleaved, so that the machine's swings hit both
        for method in figures:
            figures[method].append(one_start(method))
    for method, runs in figures.items():
        ready = statistics.median(r for r, _ in runs)
        cpu = statistics.median(c for _, c in runs)
        print(f"{method:5}: ready in {ready:.3f} s of wall time, {cpu:.3f} s of the worker's CPU")
    spawn_cpu = statistics.median(c for _, c in figures["spawn"])
    fork_cpu = statistics.median(c for _, c in figures["fork"])
    print(f"fork saves {spawn_cpu - fork_cpu:.3f} s of CPU a session (x{spawn_cpu / fork_cpu:.0f})")


if __name__ == "__main__":
    main()
