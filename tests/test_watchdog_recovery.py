"""A station that stalls mid-flight (stopped with SIGSTOP, as a loaded machine stalls it)
trips the vehicle's watchdog; it re-arms, plans the rest from the measured pose, and still
parks. Asserted on the emulator's ground truth."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from tests.session_helpers import TIME_SCALE, final_pose

ROOT = Path(__file__).resolve().parent.parent


def test_a_stalled_station_re_arms_after_the_watchdog_and_still_parks(tmp_path) -> None:
    cmd = [sys.executable, "-m", "station", "run", "park", "--out", str(tmp_path)]
    station = subprocess.Popen(
        [*cmd, "--time-scale", str(TIME_SCALE)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert station.stdout is not None
    lines = []
    for line in station.stdout:
        lines.append(line)
        if " leg: " in line:
            break
    # a second of wall time into the 16 s leg, stop the station for 1 s: at time scale 2
    # that is 2 s of vehicle time without a command, four times the 500 ms watchdog
    time.sleep(1.0)
    os.kill(station.pid, signal.SIGSTOP)
    time.sleep(1.0)
    os.kill(station.pid, signal.SIGCONT)
    lines += station.stdout.readlines()
    assert station.wait(120) == 0, "".join(lines)
    folder = Path(
        next(ln for ln in lines if ln.startswith("session folder:")).split(": ", 1)[1].strip()
    )
    summary = json.loads((folder / "summary.json").read_text())
    assert len(summary["watchdog_trips"]) == 1
    assert any("watchdog tripped" in ln and "re-arming" in ln for ln in lines)
    records = [json.loads(x) for x in (folder / "truth.jsonl").read_text().splitlines()[1:]]
    modes = [r["mode"] for r in records]
    tripped = modes.index("FAILSAFE")
    assert "ARMED" in modes[tripped:]  # armed again after the trip
    p, _ = final_pose(records)
    assert 1000 * float(np.linalg.norm(p - np.array([0.0, 0.05, 0.0]))) <= 2.0
