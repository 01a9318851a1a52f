"""kill -9 of each of the station's processes in turn, mid-session, as a user's machine
might (the out-of-memory killer, a slip of `kill`): the station says what died in one
line, exits with the documented status, keeps every frame it recorded, and leaves a
vehicle that still runs disarmed with its props at zero. (The station itself killed:
tests/test_lifetime.py.)"""

from __future__ import annotations

import json
import os
import re
import signal
import time
from pathlib import Path

import pytest

from station.runtime import frame_log
from station.session.control.planning_pool import PLANNER_NAME
from tests.processes import children
from tests.session_helpers import (
    communicate_or_dump,
    session_folder,
    station_process,
    station_run_to_first_leg,
)


def _children(pid: int) -> dict[int, str]:
    """The station's child processes, pid -> name and command line."""
    out = {}
    for child in children(pid):
        try:
            proc = Path(f"/proc/{child}")
            out[child] = (proc / "comm").read_text() + (proc / "cmdline").read_bytes().decode()
        except OSError:
            continue
    return out


def _kill_child(station_pid: int, marker: str, deadline_s: float = 30.0) -> None:
    """SIGKILL the station's child whose command line has `marker`, once it runs."""
    deadline = time.monotonic() + deadline_s  # a bound on waiting, not a timing claim
    while time.monotonic() < deadline:
        for pid, cmdline in _children(station_pid).items():
            if marker in cmdline:
                os.kill(pid, signal.SIGKILL)
                return
        time.sleep(0.01)
    raise AssertionError(f"no child process with {marker!r} appeared")


def _frames(folder: Path) -> list[dict]:
    """frames.bin, every record whole."""
    contents = frame_log.read(folder)
    assert not contents.cut_off
    return [frame.record() for frame in contents.frames]


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads /proc")
def test_a_killed_planning_worker_stops_the_session_in_one_line_and_disarmed(tmp_path) -> None:
    station = station_process("run", "park", "--out", str(tmp_path))
    _kill_child(station.pid, PLANNER_NAME)
    out = communicate_or_dump(station, 120)  # it hung once in CI: then, where it stood
    assert station.returncode == 1, out  # the session stopped: its checks fail
    assert "Traceback" not in out
    stopped = [ln for ln in out.splitlines() if "session stopped:" in ln]
    assert len(stopped) == 1 and "the planning worker process died" in stopped[0], out
    folder = session_folder(out.splitlines())
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["ended"] == "stopped" and "planning worker" in summary["error"]
    assert _frames(folder)[-1]["msg"] == "HELLO_ACK"  # to the closing handshake
    ticks = (folder / "truth.jsonl").read_text().splitlines()
    last = json.loads(ticks[-1])
    assert last["mode"] == "DISARMED" and last["cmd"] == [0] * 6


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads /proc")
def test_a_killed_vehicle_is_a_link_failure_in_one_line(tmp_path) -> None:
    station, lines = station_run_to_first_leg("park", "--time-scale", "2", "--out", str(tmp_path))
    assert station.stdout is not None
    time.sleep(1.0)  # into the leg
    _kill_child(station.pid, "firmware_sim")
    lines += station.stdout.readlines()
    assert station.wait(timeout=60) == 3, "".join(lines)  # the link failed mid-session
    text = "".join(lines)
    assert "Traceback" not in text
    stopped = [ln for ln in lines if "session stopped:" in ln]
    assert len(stopped) == 1 and "link lost" in stopped[0], text
    assert "the vehicle's side of the port closed" in stopped[0], text
    folder = session_folder(lines)
    frames = _frames(folder)
    assert sum(f["msg"] == "MOTOR_CMD" for f in frames) > 20  # the leg, kept
    assert json.loads((folder / "summary.json").read_text())["ended"] == "link-failed"


def _tiny_folder(path: Path, size: str) -> bool:
    """A tmpfs of `size` at `path`, as a full disk is; False where mounting is not allowed."""
    import subprocess

    path.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
        capture_output=True,
    )
    return done.returncode == 0


def test_a_results_folder_that_fills_up_stops_the_session_in_one_line(tmp_path) -> None:
    """The disk fills mid-session: the station stops with the props zeroed and the vehicle
    disarmed (its truth log, on a disk with room, ends so), says which file the folder
    refused (whichever met the full disk first), prints the summary it could not write,
    and exits 2."""
    import subprocess

    from station.runtime.sim_process import SimProcess

    full = tmp_path / "full"
    if not _tiny_folder(full, "200k"):
        pytest.skip("this machine does not let the tests mount a small tmpfs")
    try:
        truth_file = tmp_path / "truth.jsonl"
        with SimProcess("--lockstep", "--truth-log", str(truth_file)) as sim:
            station = station_process("run", "park", "--port", sim.port, "--out", str(full))
            out, _ = station.communicate(timeout=120)
            time.sleep(0.5)  # the vehicle reads what was said to it
        assert station.returncode == 2, out
        assert "Traceback" not in out
        stopped = [ln for ln in out.splitlines() if "session stopped:" in ln]
        assert len(stopped) == 1, out
        # whichever of the files written as the session goes met the full disk first
        assert re.search(
            r"cannot write (frames\.bin|telemetry\.csv|session\.mcap): "
            "No space left on device",
            stopped[0],
        ), stopped[0]
        assert "the folder took no summary: No space left on device" in out
        (folder,) = full.iterdir()
        frames = _frames(folder)  # every line it kept is whole
        assert sum(f["msg"] == "MOTOR_CMD" for f in frames) > 20
        last = json.loads(truth_file.read_text().splitlines()[-1])
        assert last["mode"] == "DISARMED" and last["cmd"] == [0] * 6
    finally:
        subprocess.run(["umount", str(full)], check=False)
