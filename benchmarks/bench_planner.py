"""Planner speed: for each authority, the time to synthesize and refine one script (to a
terminal error below 1e-9), and the exact-flow integration rate in control samples per second.

Goal: a refined script in under 1 s on one core.

    python3 benchmarks/bench_planner.py [--targets N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from benchmarks.machine import describe
from station.planning.authority import Authority
from station.planning.flow import ScriptFlow
from station.planning.paper_scripts import park_b
from station.planning.refine import refine, synthesize


def authorities() -> list[tuple[str, Authority]]:
    out = [(f"example ({n})", Authority.parse(n)) for n in "abc"]
    for p in range(1, 7):
        out.append((f"prop {p} dead", Authority.from_healthy_props(set(range(1, 7)) - {p})))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=10, help="random targets per authority")
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    print(f"machine: {describe()}")
    rng = np.random.default_rng(2026)
    worst = 0.0
    for label, auth in authorities():
        times, steps = [], []
        for _ in range(args.targets):
            g = rng.uniform(-1, 1, 6)
            g = 0.2 * g / np.abs(g).max()
            t0 = time.perf_counter()
            r = synthesize(auth, g, t_f=20.0, eps=0.1)
            times.append(time.perf_counter() - t0)
            steps.append(r.steps)
        worst = max(worst, max(times))
        print(
            f"{label:>14} {auth!s:<24} median {statistics.median(times) * 1e3:6.1f} ms, "
            f"max {max(times) * 1e3:6.1f} ms, Newton steps {min(steps)}..{max(steps)}"
        )
    s = park_b([0, 0, 0, 0, 0.05, 0], 16, 0.14, 3)
    t0 = time.perf_counter()
    r = refine(s)
    print(
        f"refine park-b (paper script + corrections): {(time.perf_counter() - t0) * 1e3:.1f} ms, "
        f"{r.steps} steps, error {r.error:.1e}"
    )
    flow = ScriptFlow(s)
    n = 200
    t0 = time.perf_counter()
    for _ in range(n):
        flow.end()
    dt = (time.perf_counter() - t0) / n
    samples = len(flow.grid.t_gauss)
    print(
        f"exact flow: {samples} control samples ({len(flow.grid.h)} sixth-order Magnus steps) "
        f"in {dt * 1e3:.2f} ms = {samples / dt:,.0f} samples/s"
    )
    print(
        f"slowest refined script: {worst:.3f} s (goal < 1 s: {'met' if worst < 1 else 'NOT met'})"
    )


if __name__ == "__main__":
    main()
