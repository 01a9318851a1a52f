"""A station that stalls mid-flight (stopped with SIGSTOP, as a loaded machine stalls it)
trips the vehicle's watchdog; it re-arms, plans the rest from the measured pose, and still
parks. Asserted on the emulator's ground truth."""

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from station.runtime import frame_log
from tests.processes import resume, stop
from tests.session_helpers import (
    TIME_SCALE,
    final_pose,
    gamma3_deg,
    session_folder,
    station_run_to_first_leg,
)


def _run_stalled(
    tmp_path, session: str, moment: Callable[[Path], None]
) -> tuple[dict, list[dict], list[str]]:
    """Run `session` as its own process at the tests' time scale and stop it (SIGSTOP) for
    1 s of wall time once `moment` (given the session folder) returns: at time scale 2 that
    is 2 s of vehicle time without a command, four times the 500 ms watchdog."""
    station, lines = station_run_to_first_leg(
        session, "--out", str(tmp_path), "--time-scale", str(TIME_SCALE)
    )
    assert station.stdout is not None
    moment(next(tmp_path.glob(f"{session}-*")))
    stop(station.pid)
    time.sleep(1.0)
    resume(station.pid)
    lines += station.stdout.readlines()
    station.wait(180)
    folder = session_folder(lines)
    summary = json.loads((folder / "summary.json").read_text())
    # it went on to the end (its own checks are each test's to weigh: a pause mid-script
    # costs the tank experiment a degree or two against a forecast that has none)
    assert summary["ok"], "".join(lines)
    records = [json.loads(x) for x in (folder / "truth.jsonl").read_text().splitlines()[1:]]
    return summary, records, lines


def _into_the_leg(wall_s: float) -> Callable[[Path], None]:
    return lambda _folder: time.sleep(wall_s)


def _after_the_script(script_s: float) -> Callable[[Path], None]:
    """Once the station has streamed `script_s` of vehicle time past its first non-zero
    command (read from its frame log, written frame by frame): the props are spinning down."""

    def wait(folder: Path) -> None:
        log = folder / "frames.bin"
        first, seen = None, 0
        deadline = time.monotonic() + 120  # a bound on waiting, not a timing claim
        while time.monotonic() < deadline:
            frames = frame_log.read(log).frames  # not a record still being written
            new, seen = frames[seen:], len(frames)
            for frame in new:  # each frame looked at once, not at every poll
                r = frame.record()
                if r["dir"] != "tx" or r["msg"] != "MOTOR_CMD":
                    continue
                if first is None and any(r["commands"]):
                    first = r["vehicle_t"]
                if first is not None and r["vehicle_t"] >= first + script_s + 0.1:
                    return
            time.sleep(0.01)
        raise AssertionError(f"the station never streamed {script_s} s past its first command")

    return wait


def test_a_stalled_station_re_arms_after_the_watchdog_and_still_parks(tmp_path) -> None:
    summary, records, lines = _run_stalled(tmp_path, "park", _into_the_leg(1.0))
    assert summary["passed"], "".join(lines)
    assert len(summary["watchdog_trips"]) == 1
    assert any("watchdog tripped" in ln and "re-arming" in ln for ln in lines)
    modes = [r["mode"] for r in records]
    tripped = modes.index("FAILSAFE")
    assert "ARMED" in modes[tripped:]  # armed again after the trip
    p, _ = final_pose(records)
    assert 1000 * float(np.linalg.norm(p - np.array([0.0, 0.05, 0.0]))) <= 2.0


def test_the_tank_experiment_goes_on_from_where_the_watchdog_cut_it(tmp_path) -> None:
    """Roll and pitch pairs reach rotations only: the station cannot plan the cut flight
    again from the measured pose, so it flies the rest of the script from where the trip cut
    it, and the vehicle still yaws most of the way round: 162.1 degrees against the
    forecast's 164.1 (docs/station.md). The pause is the machine's in real time (1 s of wall
    time at time scale 2, stopped with SIGSTOP, ends where the process wakes), and with the
    props' lag it costs a few degrees: held to 15 of the forecast, the margin a late wake-up
    of this loaded machine needs."""
    summary, records, lines = _run_stalled(tmp_path, "tank-experiment", _into_the_leg(5.0))
    assert len(summary["watchdog_trips"]) == 1, "".join(lines)
    assert any("goes on from where the watchdog cut it" in ln for ln in lines)
    _, r = final_pose(records)
    predicted = float(np.degrees(summary["plans"][0]["predicted_gamma"][2]))
    print(
        f"\ntank experiment cut by the watchdog: yaw {gamma3_deg(r):.1f}, forecast {predicted:.1f}"
    )
    assert abs(gamma3_deg(r) - predicted) <= 15


def test_a_trip_while_the_props_spin_down_ends_the_flight_as_flown(tmp_path) -> None:
    """The station stalls just after the tank experiment's last command, while the props spin
    down: the watchdog trips after the script was flown whole. The station re-arms and ends
    the flight there (it used to take the flight as cut, and, its roll and pitch pairs
    reaching rotations only, stop with "not controllable"); the trip changed nothing, as the
    commands were 0 already, so the yaw is the forecast's."""
    summary, records, lines = _run_stalled(tmp_path, "tank-experiment", _after_the_script(58.0))
    assert len(summary["watchdog_trips"]) == 1, "".join(lines)
    assert summary["watchdog_trips"][0] >= summary["t_start"] + 58.0  # vehicle time
    assert any("the script had been flown whole" in ln for ln in lines)
    _, r = final_pose(records)
    predicted = float(np.degrees(summary["plans"][0]["predicted_gamma"][2]))
    assert len(summary["plans"]) == 1
    assert abs(gamma3_deg(r) - predicted) <= 1.0
