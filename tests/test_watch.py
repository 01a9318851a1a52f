"""`scamp-station watch`: what the vehicle says, and nothing said to it but HELLO and the
rates asked for."""

import json
import subprocess
import sys

from station.runtime.sim_process import SimProcess
from tests.session_helpers import ROOT, station_process


def _watch(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "station", "watch", *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )


def test_watch_shows_status_and_pose_and_commands_nothing(tmp_path) -> None:
    summary = tmp_path / "sim.json"
    with SimProcess("--time-scale", "4", "--summary-json", str(summary)) as sim:
        # a line every vehicle second: 250 ms of wall time, longer than this machine stalls
        run = _watch("--port", sim.port, "--seconds", "4", "--every", "1", "--pose-ms", "100")
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].startswith("vehicle 'SCAMPSIM' on ") and "time scale 4" in lines[0]
    body = lines[1:-1]
    assert len(body) == 4  # 4 vehicle seconds, a line a second
    assert all("DISARMED" in ln and "health 1 2 3 4 5 6" in ln and "pose " in ln for ln in body), (
        run.stdout
    )
    assert lines[-1].startswith("link: frames_sent 2,")  # HELLO and SET_RATE, nothing else
    vehicle = json.loads(summary.read_text())
    assert vehicle["violations"] == {}


def test_watch_names_a_port_it_cannot_open() -> None:
    run = _watch("--port", "/dev/does-not-exist", "--seconds", "1")
    assert run.returncode == 2
    assert run.stderr.strip() == (
        "scamp-station: cannot open /dev/does-not-exist: No such file or directory"
    )


def test_watch_refuses_a_nonpositive_interval() -> None:
    run = _watch("--every", "0")
    assert run.returncode == 2 and "argument --every: 0 must be a positive number" in run.stderr


def test_ctrl_c_ends_a_watch_with_the_counters() -> None:
    import signal
    import time

    watch = station_process("watch", "--time-scale", "4", "--every", "0.5")
    assert watch.stdout is not None
    lines = [watch.stdout.readline(), watch.stdout.readline()]  # HELLO_ACK, then a STATUS
    time.sleep(0.2)
    watch.send_signal(signal.SIGINT)
    lines += watch.stdout.readlines()
    assert watch.wait(20) == 0, lines
    assert lines[0].startswith("vehicle 'SCAMPSIM'") and "DISARMED" in lines[1], lines
    assert lines[-1].startswith("link: frames_sent 1,")
    assert not any("Traceback" in ln for ln in lines)
