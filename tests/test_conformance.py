"""scamp-conformance against scamp-sim (both as processes), and against a broken vehicle."""

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import protocol as p
from conformance import run_suite
from firmware_sim import Emulator, EmulatorConfig
from firmware_sim.pty_server import PtyServer
from station.runtime.sim_process import SimProcess


def _conformance(*words: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "conformance.cli", *words],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_scamp_sim_passes_conformance(tmp_path) -> None:
    summary_file = tmp_path / "summary.json"
    with SimProcess("--time-scale", "4", "--summary-json", str(summary_file)) as sim:
        run = _conformance(sim.port)
    summary = json.loads(summary_file.read_text())
    print(run.stdout)
    lines = run.stdout.strip().splitlines()
    assert run.returncode == 0, run.stdout + run.stderr
    assert lines[-1].endswith(" passed, 0 failed")
    assert int(lines[-1].split()[0]) >= 40
    assert all(line.startswith("PASS ") for line in lines[:-1])
    assert sim.returncode == 0
    # the referee saw what the suite provoked on purpose, and nothing it did not
    assert summary["violations"]["bad_crc"] == 1
    assert summary["uart_overruns"] == 0


def test_real_firmware_mode_denies_sim_control(tmp_path) -> None:
    with SimProcess("--time-scale", "4", "--no-sim-control") as sim:
        results = run_suite(sim.port)
    by_name = {r.name: r for r in results}
    assert all(r.passed for r in results), [r.line() for r in results if not r.passed]
    assert {"sim.fault_denied", "sim.reset_denied", "sim.current_denied"} <= set(by_name)


class _LazyWatchdogVehicle(Emulator):
    """A firmware bug on purpose: the watchdog never trips, STATUS comes every 120 ms."""

    def tick(self) -> None:
        self._last_feed_s = self.time_s
        stream = self.streams[p.MsgType.STATUS]
        if stream.period_ms == 100:
            stream.period_ms = 120
        super().tick()


@pytest.fixture
def broken_vehicle():
    emu = _LazyWatchdogVehicle(EmulatorConfig(time_scale=4))
    server = PtyServer(emu)
    thread = threading.Thread(target=server.serve, daemon=True)
    thread.start()
    yield server.path
    server.stop()
    thread.join(5)
    server.close()


def test_conformance_fails_a_broken_vehicle(broken_vehicle) -> None:
    run = _conformance(broken_vehicle)
    assert run.returncode == 1
    failed = [line for line in run.stdout.splitlines() if line.startswith("FAIL")]
    assert any("watchdog.trips" in line for line in failed), run.stdout
    assert any("status.default_period" in line and "120" in line for line in failed), run.stdout
    assert run.stdout.strip().splitlines()[-1].endswith(f" {len(failed)} failed")


def test_conformance_names_a_port_it_cannot_open() -> None:
    run = _conformance("/dev/does-not-exist")
    assert run.returncode == 2
    # the OS's reason, once (pyserial words it three times over)
    assert run.stderr.strip() == (
        "scamp-conformance: cannot open /dev/does-not-exist: No such file or directory"
    )


def _key(tmp_path, name: str = "k") -> Path:
    key = tmp_path / name
    fd = os.open(key, os.O_WRONLY | os.O_CREAT, 0o600)
    os.write(fd, os.urandom(32).hex().encode() + b"\n")
    os.close(fd)
    return key


def test_scamp_sim_passes_the_signed_conformance(tmp_path) -> None:
    """scamp-conformance --key: the handshake, a replay, a forged tag, a reflected frame,
    an unsigned frame, a stranger's HELLO_SIGNED mid-session and 1,100 frames lost, each as
    docs/protocol.md's signed sessions say, against scamp-sim holding the same key."""
    key = _key(tmp_path)
    summary_file = tmp_path / "summary.json"
    with SimProcess("--time-scale", "4", "--key", str(key), "--summary-json",
                    str(summary_file)) as sim:  # fmt: skip
        run = _conformance("--key", str(key), sim.port)
    lines = run.stdout.strip().splitlines()
    assert run.returncode == 0, run.stdout + run.stderr
    names = {line.split()[1].rstrip(":") for line in lines[:-1]}
    assert {"signed.replay", "signed.forged_tag", "signed.reflected", "signed.unsigned",
            "signed.stranger_hello.session_goes_on", "signed.after_1100_lost",
            "signed.new_session"} <= names  # fmt: skip
    assert all(line.startswith("PASS ") for line in lines[:-1])
    # the vehicle counted what the suite sent it to refuse: five, and the stranger's answer
    # is the station's to refuse, not the vehicle's
    assert json.loads(summary_file.read_text())["rx_auth_failures"] == 5


def test_signed_conformance_fails_a_vehicle_without_the_key(tmp_path) -> None:
    with SimProcess("--time-scale", "4", "--key", str(_key(tmp_path, "theirs"))) as sim:
        run = _conformance("--key", str(_key(tmp_path)), sim.port)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "FAIL signed.handshake: a HELLO_ACK_SIGNED whose tag does not verify" in run.stdout
