"""Ctrl-C in the middle of a session: the station stops the vehicle, keeps what it recorded,
and says where it is, without a traceback."""

import json
import signal
import time

from station.runtime import frame_log
from station.runtime.sim_process import SimProcess
from tests.session_helpers import session_folder, station_run_to_first_leg


def test_ctrl_c_mid_session_disarms_the_vehicle_and_keeps_the_session_folder(tmp_path) -> None:
    truth_file = tmp_path / "truth.jsonl"
    with SimProcess("--time-scale", "2", "--truth-log", str(truth_file)) as sim:
        station, lines = station_run_to_first_leg(
            "park", "--port", sim.port, "--out", str(tmp_path)
        )
        time.sleep(0.5)
        station.send_signal(signal.SIGINT)
        lines += station.stdout.readlines()
        code = station.wait(30)
        time.sleep(0.3)  # the vehicle reads what was said to it last
    text = "".join(lines)
    assert code == 130, text
    assert "Traceback" not in text
    assert "session stopped: interrupted by the operator (Ctrl-C)" in text
    assert text.rstrip().endswith("scamp-station: interrupted")

    folder = session_folder(lines)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["error"] == "interrupted by the operator (Ctrl-C)" and not summary["passed"]
    frames = list(frame_log.records(folder))
    assert sum(f["dir"] == "tx" and f["msg"] == "MOTOR_CMD" for f in frames) > 20
    ticks = [json.loads(ln) for ln in truth_file.read_text().splitlines()[1:]]
    assert ticks[-1]["mode"] == "DISARMED"
    assert ticks[-1]["cmd"] == [0] * 6


def test_ctrl_c_to_the_process_group_still_disarms_the_embedded_vehicle(tmp_path) -> None:
    """A terminal sends SIGINT to the whole process group: the embedded scamp-sim and the
    planning worker are out of its reach, so the station finishes its shutdown on a vehicle
    that still listens (lockstep, the default)."""
    import os

    station, lines = station_run_to_first_leg(
        "park-yaw-failure", "--out", str(tmp_path), own_group=True
    )
    assert station.stdout is not None
    os.killpg(station.pid, signal.SIGINT)
    lines += station.stdout.readlines()
    code = station.wait(60)
    text = "".join(lines)
    assert code == 130, text
    assert "Traceback" not in text
    folder = session_folder(lines)
    ticks = [json.loads(ln) for ln in (folder / "truth.jsonl").read_text().splitlines()[1:]]
    assert ticks[-1]["mode"] == "DISARMED"
    assert ticks[-1]["cmd"] == [0] * 6
