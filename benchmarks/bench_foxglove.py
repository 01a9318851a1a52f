"""What the Foxglove recording and live view cost the command stream (issue 15).

Runs `scamp-station run park --time-scale 1` (real time: in lockstep the stream has no
jitter to measure) three ways in the same run, round-robin so that the machine's state is
shared: without the live view; with the live view and nobody connected; with a WebSocket
client connected and subscribed to every channel. Each run records session.mcap. It prints
the stream's lateness (p50, p99, max, from the session summary) and the messages the client
received, and, for the recorder alone, microseconds per POSE and per MOTOR_CMD in-process.

    python3 benchmarks/bench_foxglove.py [--runs N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.machine import describe

ROOT = Path(__file__).resolve().parent.parent
WAYS = ("no live view", "live, nobody connected", "live, a client subscribed to all")


def client(url: str, received: list[int], stop: threading.Event) -> None:
    import websockets.sync.client

    with websockets.sync.client.connect(url, subprotocols=["foxglove.sdk.v1"]) as ws:
        next_id = 1
        while not stop.is_set():
            try:
                data = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:  # the session ended and its server closed
                return
            if isinstance(data, str):
                op = json.loads(data)
                if op["op"] == "advertise":
                    subs = []
                    for channel in op["channels"]:
                        subs.append({"id": next_id, "channelId": channel["id"]})
                        next_id += 1
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            else:
                received[0] += 1


def one_run(way: int, out: Path) -> dict[str, object]:
    cmd = [sys.executable, "-m", "station", "run", "park", "--time-scale", "1", "--out", str(out)]
    if way > 0:
        cmd += ["--foxglove", "0"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    received, stop = [0], threading.Event()
    thread = None
    folder = None
    for line in proc.stdout:
        if way == 2 and "Foxglove live view: connect to " in line and thread is None:
            url = line.rsplit(" ", 1)[1].strip()
            thread = threading.Thread(target=client, args=(url, received, stop), daemon=True)
            thread.start()
        if line.startswith("session folder:"):
            folder = Path(line.split(": ", 1)[1].strip())
    proc.wait()
    stop.set()
    if thread is not None:
        thread.join(timeout=5)
    assert folder is not None, "the session did not say its folder"
    summary = json.loads((folder / "summary.json").read_text())
    return {"jitter": summary["jitter_ms"], "passed": summary["passed"], "received": received[0]}


def recorder_us(n: int = 2000) -> tuple[float, float]:
    """Microseconds the recorder takes per POSE (transform, poses, gamma, scene) and per
    MOTOR_CMD (commands, wire), with a path that grows as a session's does."""
    import numpy as np

    import protocol as p
    from station.session.records.foxglove_record import FoxgloveRecord

    with tempfile.TemporaryDirectory() as d:
        record = FoxgloveRecord(Path(d) / "s.mcap")
        record.target(0.0, np.eye(4))
        command = p.MotorCmd((10, -20, 30, -40, 50, -60))
        raw = command.to_frame(1)
        start = time.perf_counter()
        for k in range(n):
            pose = p.Pose(100 * k, (k, 2 * k, 0), (16384, 0, 0, 0))
            record.wire("rx", k & 0xFF, pose, 0.1 * k, pose.to_frame(k & 0xFF))
        per_pose = (time.perf_counter() - start) / n
        start = time.perf_counter()
        for k in range(n):
            record.wire("tx", k & 0xFF, command, 0.02 * k, raw)
        per_command = (time.perf_counter() - start) / n
        record.close()
    return 1e6 * per_pose, 1e6 * per_command


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=2, help="runs of each way (default 2)")
    args = ap.parse_args()
    print(describe())
    per_pose, per_command = recorder_us()
    print(f"recorder, in-process: {per_pose:.0f} us a POSE, {per_command:.0f} us a MOTOR_CMD")
    results: dict[int, list[dict[str, object]]] = {w: [] for w in range(len(WAYS))}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.runs):
            for way in range(len(WAYS)):
                results[way].append(one_run(way, Path(d)))
    print(
        "park, real time x1, stream lateness in vehicle ms (median of runs; each run's p50/p99/max)"
    )
    for way, name in enumerate(WAYS):
        runs = results[way]
        cells = [runs[i]["jitter"] for i in range(len(runs))]
        p99 = statistics.median(float(c["p99"]) for c in cells)  # type: ignore[index]
        worst = max(float(c["max"]) for c in cells)  # type: ignore[index]
        p50 = statistics.median(float(c["p50"]) for c in cells)  # type: ignore[index]
        passed = sum(bool(r["passed"]) for r in runs)
        got = [int(r["received"]) for r in runs]  # type: ignore[call-overload]
        extra = f", client received {statistics.median(got):.0f} messages" if way == 2 else ""
        print(
            f"  {name:36s} p50 {p50:5.2f}  p99 {p99:6.2f}  max {worst:7.2f}  "
            f"passed {passed}/{len(runs)}{extra}"
        )


if __name__ == "__main__":
    main()
