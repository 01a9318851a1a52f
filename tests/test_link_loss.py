"""A vehicle that falls silent mid-session (scamp-sim stopped with SIGSTOP, as a dead uplink
looks to a station): the session stops with one line that names it, keeps what it recorded,
and its parting zero and disarm reach the vehicle once it hears again."""

import json
import time
from pathlib import Path

from station.runtime import frame_log
from station.runtime.sim_process import SimProcess
from tests.processes import resume, stop
from tests.session_helpers import session_folder, station_run_to_first_leg


def test_a_vehicle_silent_mid_session_stops_it_by_name_and_is_disarmed(tmp_path) -> None:
    truth_file = tmp_path / "truth.jsonl"
    with SimProcess("--time-scale", "2", "--truth-log", str(truth_file)) as sim:
        assert sim._proc is not None
        station, lines = station_run_to_first_leg(
            "park", "--port", sim.port, "--out", str(tmp_path)
        )
        time.sleep(0.5)
        stop(sim._proc.pid)
        try:
            lines += station.stdout.readlines()
            code = station.wait(60)
        finally:
            resume(sim._proc.pid)
        _until_disarmed(truth_file)  # the vehicle reads what was said to it meanwhile
    text = "".join(lines)
    assert code == 3, text  # the link failed mid-session
    assert "Traceback" not in text
    stopped = [ln for ln in lines if "session stopped:" in ln]
    assert len(stopped) == 1 and "vehicle silent for more than 1.5 s" in stopped[0], text

    folder = session_folder(lines)
    summary = json.loads((folder / "summary.json").read_text())
    assert "vehicle silent" in summary["error"] and not summary["passed"]
    frames = list(frame_log.records(folder))
    sent = [f for f in frames if f["dir"] == "tx"]
    assert len(sent) > 100  # the leg streamed before the silence, and all of it was kept
    assert [f["msg"] for f in sent[-2:]] == ["MOTOR_CMD", "ARM"]
    assert sent[-2]["commands"] == [0] * 6 and sent[-1]["arm"] is False

    ticks = [json.loads(ln) for ln in truth_file.read_text().splitlines()[1:]]
    assert ticks[-1]["mode"] == "DISARMED"
    assert ticks[-1]["cmd"] == [0] * 6


def _until_disarmed(truth_file: Path, within_s: float = 30.0) -> None:
    """Until the vehicle's truth log, as it writes it, ends on a tick DISARMED: resumed,
    the vehicle trips its watchdog first and reads the parting disarm after, and on a
    loaded machine how soon is not a fixed sleep's to say. (The test then reads the log
    whole, as the vehicle closes it.)"""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        whole = truth_file.read_text().rpartition("\n")[0].rpartition("\n")[2]
        if '"mode": "DISARMED"' in whole:
            return
        time.sleep(0.05)
