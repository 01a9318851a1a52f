"""Every way a user reaches a vehicle on a port: the pty itself, `spy://` (with a hex dump
of the line), `socket://` behind a raw TCP bridge, and `rfc2217://` behind a real RFC 2217
server (ser2net, a lab's serial-over-network box). Each flies the same session to its end,
on a `scamp-sim --lockstep` started apart, and moves the vehicle the same way: the station
meets a vehicle on a port in real time before it engages lockstep, so the vehicle's clock
stands elsewhere at arming on each run, but every tick armed is the same."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from station.runtime.sim_process import SimProcess
from tests.rfc2217_server import rfc2217_server
from tests.session_helpers import ROOT


def _fly(port: str, out: Path) -> tuple[subprocess.CompletedProcess[str], Path]:
    run = subprocess.run(
        [sys.executable, "-m", "station", "run", "park", "--port", port, "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    return run, next(out.iterdir())


def _flown(way: str, tmp_path: Path) -> list[dict]:
    """park flown over `way` on a vehicle of its own; that vehicle's ticks while armed,
    without their times."""
    base = tmp_path / way
    base.mkdir()
    truth = base / "truth.jsonl"
    with SimProcess("--lockstep", "--truth-log", str(truth)) as sim:
        if way in ("socket", "rfc2217"):
            with rfc2217_server(sim.port, telnet=way == "rfc2217") as server:
                # pyserial's RFC 2217 client waits 3 s for each option's answer by default;
                # the test's server shares a loaded worker's process: give it 30
                url = server.url + ("&timeout=30" if way == "rfc2217" else "")
                run, folder = _fly(url, base / "out")
        elif way == "spy":
            dump = base / "hex.txt"
            run, folder = _fly(f"spy://{sim.port}?file={dump}", base / "out")
            assert dump.stat().st_size > 10_000, way  # the line, dumped
        else:
            run, folder = _fly(sim.port, base / "out")
    text = run.stdout + run.stderr
    assert run.returncode == 0, f"{way}: {text}"
    assert "Traceback" not in text and "internal error" not in text, way
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["passed"] and summary["clock"]["kind"] == "lockstep", way
    ticks = [json.loads(line) for line in truth.read_text().splitlines()[1:]]
    assert ticks[-1]["mode"] == "DISARMED" and ticks[-1]["cmd"] == [0] * 6, way
    return [{k: v for k, v in t.items() if k != "t"} for t in ticks if t["mode"] == "ARMED"]


def test_each_port_url_flies_a_session_to_its_end_the_same_way(tmp_path) -> None:
    armed = {way: _flown(way, tmp_path) for way in ("pty", "spy", "socket", "rfc2217")}
    # lockstep: the vehicle moved the same way whatever carried its bytes
    assert len(armed["pty"]) > 500
    assert all(ticks == armed["pty"] for ticks in armed.values())


def test_sim_url_is_the_emulator_in_process_with_the_same_truth(tmp_path) -> None:
    """`sim://` (the emulator in the station's process, found through the entry point
    scamp.port_handlers) flies park to the byte the same truth log as scamp-sim --lockstep
    on a pty, the station's embedded vehicle."""
    from firmware_sim.urlhandler.protocol_sim import sim_url

    truth = tmp_path / "in-process.jsonl"
    url = sim_url(["--lockstep", "--seed", "0", "--truth-log", str(truth), "--pendulum-tau", "0"])
    run, folder = _fly(url, tmp_path / "in-process")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "vehicle 'SCAMPSIM' on sim://" in run.stdout
    embedded = subprocess.run(
        [sys.executable, "-m", "station", "run", "park", "--out", str(tmp_path / "pty")],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert embedded.returncode == 0, embedded.stdout + embedded.stderr
    (pty_folder,) = (tmp_path / "pty").iterdir()
    assert truth.read_bytes() == (pty_folder / "truth.jsonl").read_bytes()
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["passed"] and summary["clock"]["kind"] == "lockstep"
