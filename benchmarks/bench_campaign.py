"""Campaign throughput: runs per minute of a sample of level2-robustness on a LocalCluster
of 1 and 2 workers, and through a cluster given by its scheduler's address (`dask
scheduler` and `dask worker` started here, on loopback); that the three tables agree in
every column but wall time; and what 1,000 runs would take at the measured rate.

Goal (issue 13): 1,000 runs of level2-robustness in under 10 minutes on this 2-core machine.

    python3 benchmarks/bench_campaign.py [--runs N]
"""

from __future__ import annotations

import argparse
import contextlib
import math
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pyarrow.parquet as pq

from benchmarks.machine import describe

WALL = ("wall_s", "folder")


def campaign(out: Path, runs: int, *extra: str) -> tuple[float, list[dict[str, object]]]:
    started = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "station", "campaign", "level2-robustness", "--limit",
         str(runs), "--out", str(out), *extra],
        capture_output=True, text=True, timeout=7200,
    )  # fmt: skip
    wall = time.perf_counter() - started
    if proc.returncode not in (0, 1):
        raise SystemExit(f"campaign failed: {proc.stdout}{proc.stderr}")
    rows = pq.read_table(out / "results.parquet").to_pylist()
    return wall, [{k: _same(v) for k, v in r.items() if k not in WALL} for r in rows]


def _same(value: object) -> object:
    """A value as compared across tables: NaN (a metric of a run that stopped) as itself,
    since NaN != NaN would make every table differ from every other."""
    return "nan" if isinstance(value, float) and math.isnan(value) else value


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def scheduler_cluster(workers: int) -> Iterator[str]:
    """`dask scheduler` and `dask worker` on loopback, as they would run on other hosts."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    sched = subprocess.Popen(
        [*dask, "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    worker = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers",
         str(workers), "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        time.sleep(3.0)
        yield address
    finally:
        for proc in (worker, sched):
            proc.terminate()
            proc.wait(30)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40, help="runs of the sample")
    args = ap.parse_args()
    print(f"machine: {describe()}")
    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        for workers in (1, 2):
            wall, rows = campaign(Path(tmp) / f"w{workers}", args.runs, "--workers", str(workers))
            results[f"LocalCluster, {workers} worker(s)"] = (wall, rows)
        with scheduler_cluster(2) as address:
            wall, rows = campaign(Path(tmp) / "sched", args.runs, "--scheduler", address)
            results[f"scheduler {address}, 2 workers"] = (wall, rows)
    base = next(iter(results.values()))[1]
    print(f"{args.runs} runs of level2-robustness (the first {args.runs} of its 1,000 draws)")
    for label, (wall, rows) in results.items():
        per_min = 60 * len(rows) / wall
        print(
            f"  {label:40} {wall:7.1f} s  {per_min:6.1f} runs/min  1,000 runs in "
            f"{1000 / per_min:5.1f} min  passed {sum(bool(r['passed']) for r in rows)}/"
            f"{len(rows)}  same table as the first: {rows == base}"
        )
    one = 60 * args.runs / results["LocalCluster, 1 worker(s)"][0]
    two = 60 * args.runs / results["LocalCluster, 2 worker(s)"][0]
    print(f"  scaling 1 -> 2 workers: x{two / one:.2f}")


if __name__ == "__main__":
    main()
