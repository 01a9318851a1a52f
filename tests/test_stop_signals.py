"""SIGTERM (systemd, docker stop, a batch scheduler) and SIGHUP (a closed terminal), sent to
the whole process group as those send them, stop every console script that drives a vehicle
as Ctrl-C does: props zeroed, vehicle disarmed, folder written, one line, and the exit status
names the signal (143, 129)."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from tests.session_helpers import (
    first_check,
    first_leg,
    session_folder,
    station_process,
    station_run_to_first_leg,
    station_to,
)
from tests.test_campaign import BASE

STATUS = {signal.SIGTERM: 143, signal.SIGHUP: 129}


def _last_tick(truth: Path) -> dict:
    return json.loads(truth.read_text().splitlines()[-1])


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_stop_signal_to_the_group_of_a_session_disarms_and_keeps_the_folder(
    tmp_path, sig
) -> None:
    station, lines = station_run_to_first_leg(
        "park-yaw-failure", "--out", str(tmp_path), own_group=True
    )
    assert station.stdout is not None
    os.killpg(station.pid, sig)
    lines += station.stdout.readlines()
    code = station.wait(60)
    text = "".join(lines)
    assert code == STATUS[sig], text
    assert "Traceback" not in text and "leaked" not in text, text
    name = signal.Signals(sig).name
    assert f"session stopped: stopped by {name}" in text, text
    assert text.rstrip().endswith(f"scamp-station: stopped by {name}"), text
    folder = session_folder(lines)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["ended"] == "interrupted" and name in summary["error"]
    last = _last_tick(folder / "truth.jsonl")
    assert last["mode"] == "DISARMED" and last["cmd"] == [0] * 6


def test_sigterm_to_the_demo_alone_stops_each_session_it_runs(tmp_path) -> None:
    """Only the demo's own pid is signalled (kill PID): it stops its sessions the same way."""
    demo, lines = station_to(first_leg, "demo", "--out", str(tmp_path), own_group=True)
    assert demo.stdout is not None
    demo.send_signal(signal.SIGTERM)
    lines += demo.stdout.readlines()
    code = demo.wait(120)
    text = "".join(lines)
    assert code == 143, text
    assert "Traceback" not in text, text
    assert text.rstrip().endswith("scamp-station: stopped by SIGTERM"), text
    folders = [Path(ln.split("session folder: ", 1)[1].strip())
               for ln in lines if "session folder: " in ln]  # fmt: skip
    assert folders, text
    for folder in folders:
        last = _last_tick(folder / "truth.jsonl")
        assert last["mode"] == "DISARMED" and last["cmd"] == [0] * 6, folder


def test_sighup_to_identify_disarms_the_vehicle(tmp_path) -> None:
    truth = tmp_path / "truth.jsonl"
    station = station_process(
        "identify", "--out", str(tmp_path / "vehicle.toml"), "--sim", f"--truth-log {truth}",
        own_group=True,
    )  # fmt: skip
    deadline = time.monotonic() + 60  # a bound on waiting, not a timing claim
    while time.monotonic() < deadline and not (
        truth.exists() and '"ARMED"' in truth.read_text()[-4000:]
    ):
        time.sleep(0.05)
    os.killpg(station.pid, signal.SIGHUP)
    text, _ = station.communicate(timeout=60)
    assert station.returncode == 129, text
    assert "Traceback" not in text, text
    assert text.rstrip().endswith("scamp-station: stopped by SIGHUP"), text
    last = _last_tick(truth)
    assert last["mode"] == "DISARMED" and last["cmd"] == [0] * 6


def test_sigterm_to_watch_ends_it_as_ctrl_c_does() -> None:
    """watch's usual end is a signal: it commands nothing, prints its counters, exits 0."""
    station = station_process("watch", "--time-scale", "4", own_group=True)
    assert station.stdout is not None
    lines = [station.stdout.readline() for _ in range(2)]
    os.killpg(station.pid, signal.SIGTERM)
    lines += station.stdout.readlines()
    assert station.wait(30) == 0, "".join(lines)
    assert any(ln.startswith("link: ") for ln in lines), "".join(lines)
    assert "Traceback" not in "".join(lines)


@pytest.mark.parametrize(
    ("sig", "words"),
    [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "stopped by SIGTERM")],
    ids=["SIGINT", "SIGTERM"],
)
def test_a_stop_signal_to_conformance_demo_is_one_line_not_a_read_failure(sig, words) -> None:
    """conformance-demo's vehicle is out of the group's reach: a signal to the group stops
    the suite (one line, the signal's status), not the vehicle under it (it said 'read
    failed: [Errno 5]' and exited 2)."""
    station, lines = station_to(first_check, "conformance-demo", own_group=True)
    assert station.stdout is not None
    os.killpg(station.pid, sig)
    lines += station.stdout.readlines()
    code = station.wait(60)
    text = "".join(lines)
    assert code == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], text
    assert "Traceback" not in text and "Errno" not in text, text
    assert text.rstrip().endswith(f"scamp-station: {words}"), text


LONG_PARK = BASE.replace("tf = 4\n", "tf = 60\n")  # a park long enough to stop mid-flight


def test_sigterm_to_a_campaign_ends_its_runs_in_flight_disarmed(tmp_path) -> None:
    (tmp_path / "long-park.toml").write_text(LONG_PARK)
    campaign = tmp_path / "long.toml"
    campaign.write_text('name = "long"\nbase = "long-park.toml"\nseed = 3\nruns = 4\n'
                        '[[param]]\nkey = "sim.pose_noise_mm"\nvalues = [0.0, 0.4]\n')  # fmt: skip
    out = tmp_path / "out"
    station = station_process("campaign", str(campaign), "--workers", "2", "--out", str(out),
                              own_group=True)  # fmt: skip

    def armed() -> list[Path]:
        return [t for t in out.glob("sessions/*/*/truth.jsonl")
                if '"ARMED"' in t.read_text()[-4000:]]  # fmt: skip

    deadline = time.monotonic() + 120  # a bound on waiting, not a timing claim
    while time.monotonic() < deadline and not armed():
        time.sleep(0.1)
    flying = armed()
    assert flying
    os.killpg(station.pid, signal.SIGTERM)
    text, _ = station.communicate(timeout=120)
    assert station.returncode == 143, text
    assert "Traceback" not in text, text
    assert "stopped by SIGTERM" in text and "(--resume goes on)" in text, text
    endings = []
    for truth in out.glob("sessions/*/*/truth.jsonl"):
        last = _last_tick(truth)
        # a run the signal met as its vehicle was being made has its header and no tick:
        # a vehicle that never ran was never armed
        if last.get("kind") != "header":
            assert last["mode"] == "DISARMED" and last["cmd"] == [0] * 6, truth
        summary = json.loads((truth.parent / "summary.json").read_text())
        endings.append(summary["ended"])
    # every run the signal met in flight was ended and written; one that finished just
    # before it (a loaded machine reads the folders late) ended as it ended
    assert "interrupted" in endings and set(endings) <= {"interrupted", "passed", "failed"}, endings


def test_sigusr1_prints_where_each_thread_stands_and_the_session_goes_on(tmp_path) -> None:
    """`kill -USR1` of a station that seems stuck: every thread's stack on stderr
    (faulthandler), and the session flies on to its end as if nothing happened."""
    station, lines = station_run_to_first_leg("park", "--out", str(tmp_path))
    assert station.stdout is not None
    station.send_signal(signal.SIGUSR1)
    lines += station.stdout.readlines()
    assert station.wait(timeout=120) == 0, "".join(lines)
    text = "".join(lines)
    assert "Current thread" in text and "most recent call first" in text, text
    assert "PASS position_error_mm" in text
