"""Run a bundled session end to end and read the emulator's ground truth."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from station.runtime import frame_log
from station.session.runner import SessionRunner
from station.session.spec.config import Session, load

ROOT = Path(__file__).resolve().parent.parent
SESSIONS = ROOT / "station" / "bundled" / "sessions"
# For the sessions that must run in real time: the vehicle's clock twice real time, where its
# 500 ms watchdog is 250 ms of wall time, which a station on this virtual machine (it wakes
# processes tens of ms late) keeps reliably.
TIME_SCALE = 2


async def run_session(
    name: str,
    tmp_path: Path,
    extra_sim_args: tuple[str, ...] = (),
    time_scale: int | None = None,
    edit: Callable[[Session], Session] | None = None,
    seed: int | None = None,
) -> dict:
    """A bundled session, run against its embedded scamp-sim (with `extra_sim_args`), the
    session changed by `edit` first if given; it must reach its end. In lockstep, unless a
    time scale is given (then in real time at that scale). Its summary, as summary.json
    has it."""
    session = load(SESSIONS / f"{name}.toml")
    if extra_sim_args:
        session = replace(session, sim_args=session.sim_args + extra_sim_args)
    if edit is not None:
        session = edit(session)
    result = await SessionRunner(session, None, tmp_path, time_scale, seed=seed).run()
    assert result.ok, result.error
    return result.summary()  # what summary.json says


def truth(result: dict) -> list[dict]:
    lines = (Path(result["folder"]) / "truth.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines[1:]]


def final_pose(records: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    last = records[-1]
    w, x, y, z = last["q"]
    return np.array(last["p"]), Rotation.from_quat([x, y, z, w]).as_matrix()


def zeroed_after(records: list[dict], t: float, ticks: int = 10) -> float:
    """The first tick at or after vehicle time t that begins `ticks` ticks in a row with every
    command zero: Level 2 holding the props at zero, not the script's sinusoids all crossing
    zero at one tick."""
    run = 0
    for i, rec in enumerate(records):
        if rec["t"] < t or any(rec["cmd"]):
            run = 0
            continue
        run += 1
        if run == ticks:
            return records[i - ticks + 1]["t"]
    raise AssertionError(f"the commands were never held at zero after t={t:.2f} s")


def gamma3_deg(r: np.ndarray) -> float:
    return math.degrees(float(Rotation.from_matrix(r).as_euler("XYZ")[2]))


def angle_deg(r: np.ndarray) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2))))


def assert_session_folder(result: dict) -> None:
    """What a session leaves behind, as an engineer opens it: every frame sent and received
    in frames.bin, a CSV row per POSE with the commands and prop health, the plot, and the
    summary in both forms."""
    import csv

    folder = Path(result["folder"])
    frames = list(frame_log.records(folder))
    link = result["link"]
    assert sum(f["dir"] == "tx" for f in frames) == link["frames_sent"]
    assert sum(f["dir"] == "rx" for f in frames) == link["frames_received"] + link["undecodable"]
    assert all("wall" in f and "vehicle_t" in f for f in frames)
    with open(folder / "telemetry.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and {"vehicle_t", "x", "y", "gamma3", "cmd1", "cmd6", "prop_ok"} <= set(rows[0])
    times = [float(r["vehicle_t"]) for r in rows]
    assert times == sorted(times)
    png = (folder / "session.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["passed"] == result["passed"] and summary["checks"] == result["checks"]
    # the vehicle's own summary, its late ticks counted (each is in sim-summary.json)
    sim_summary = json.loads((folder / "sim-summary.json").read_text())
    assert summary["vehicle"]["late_ticks"] == len(sim_summary["late_ticks"])
    text = (folder / "summary.txt").read_text()
    assert text.startswith(f"session {result['session']}: ")
    for s in result["switches"]:
        assert f"Level 2 at t={s['time_s']:.3f} s: {s['reason']}" in text


def station_process(*args: str, own_group: bool = False) -> subprocess.Popen[str]:
    """`scamp-station ARGS` as its own process, its output (both streams) piped. Ctrl-C
    (SIGINT) reaches it as at a terminal: a shell starts background jobs with SIGINT
    ignored. With `own_group`, in a process group of its own, as a terminal's job: a test
    then signals the whole group (os.killpg), as the terminal does."""
    station = subprocess.Popen(
        [sys.executable, "-m", "station", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        start_new_session=own_group,
    )
    assert station.stdout is not None
    return station


def station_to(
    mark: Callable[[str], bool], *args: str, own_group: bool = False
) -> tuple[subprocess.Popen[str], list[str]]:
    """`scamp-station ARGS` as its own process, and its output up to the first line `mark`
    picks out."""
    station = station_process(*args, own_group=own_group)
    assert station.stdout is not None
    lines = []
    for line in station.stdout:
        lines.append(line)
        if mark(line):
            break
    return station, lines


def first_leg(line: str) -> bool:
    """The line that starts a session's first leg (the station is then streaming)."""
    return " leg: " in line


def first_check(line: str) -> bool:
    """The line of conformance-demo's first check (the suite is then under way)."""
    return line.startswith(("  PASS", "  FAIL"))


def station_run_to_first_leg(
    *args: str, own_group: bool = False
) -> tuple[subprocess.Popen[str], list[str]]:
    """`scamp-station run ARGS` as its own process, and its output up to the line that
    starts the first leg (the station is then streaming)."""
    return station_to(first_leg, "run", *args, own_group=own_group)


def communicate_or_dump(proc: subprocess.Popen[str], timeout: float) -> str:
    """proc's output once it ends; if it has not ended in `timeout` s (a hang), the stacks
    its every thread stands at (SIGUSR1: faulthandler, as every console script of ours
    registers it), then it is killed and the test fails with them."""
    try:
        out, _ = proc.communicate(timeout=timeout)
        return out
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGUSR1)
        try:
            out, _ = proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        raise AssertionError(f"still running after {timeout:g} s; where it stood:\n{out}") from None


def session_folder(lines: list[str]) -> Path:
    """The folder a `scamp-station run` said it wrote."""
    return Path(
        next(ln for ln in lines if ln.startswith("session folder:")).split(": ", 1)[1].strip()
    )


def park_yaw_failure_in(
    tmp_path: Path, current: str
) -> tuple[subprocess.CompletedProcess[str], dict]:
    """`scamp-station run park-yaw-failure` with [current] mm_s = `current` (TOML), into
    tmp_path: the run and its summary.json."""
    run = subprocess.run(
        [sys.executable, "-m", "station", "run", "park-yaw-failure", "--set",
         f"current.mm_s={current}", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    (folder,) = tmp_path.iterdir()
    return run, json.loads((folder / "summary.json").read_text())
