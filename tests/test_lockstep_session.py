"""Sessions in lockstep, as a user runs them: the same session file and seed give the same
truth log, byte for byte, and the same summary on every run, whatever else the machine is
doing; and each way lockstep can go wrong is one line."""

import contextlib
import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from station.runtime import frame_log
from station.runtime.sim_process import SimProcess
from tests.processes import children, resume, stop
from tests.session_helpers import session_folder, station_run_to_first_leg

STALL_S = 0.3


def _without_wall_clock(value: object) -> object:
    """A summary with what the wall clock decides taken out: fields named for it, the folder
    (named for the second it started), the vehicle's real-time tick lateness, the port the
    vehicle was on (the pty the operating system gave it, or sim://), and the bytes dropped
    before the first frame, and so the frames received: scamp-sim on a pty runs in real time
    until the station engages it, and a STATUS it sent then is flushed at open, cut in two
    by the flush, or (on a loaded machine, the station slower to engage) received whole."""
    if isinstance(value, dict):
        return {
            k: _without_wall_clock(v)
            for k, v in value.items()
            if "wall" not in k
            and k
            not in {
                "folder",
                "tick_jitter_ms",
                "late_ticks",
                "port",
                "dropped_bytes",
                "frames_received",
            }
        }
    if isinstance(value, list):
        return [_without_wall_clock(v) for v in value]
    return value


@contextlib.contextmanager
def _cpu_hogs(n: int) -> Iterator[None]:
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()


def _scamp_sim_of(station_pid: int) -> int:
    for child in children(station_pid):
        if "firmware_sim" in Path(f"/proc/{child}/cmdline").read_text() or "scamp-sim" in (
            Path(f"/proc/{child}/cmdline").read_text()
        ):
            return child
    raise AssertionError("the station runs no scamp-sim")


def _run(out: Path, stall: bool) -> tuple[int, str, Path]:
    """park-yaw-failure; stalled, on scamp-sim in its own process (--sim-pty), each side
    stopped in turn; else on the emulator in the station's process, the default."""
    pty = ("--sim-pty",) if stall else ()
    station, lines = station_run_to_first_leg("park-yaw-failure", "--out", str(out), *pty)
    assert station.stdout is not None
    if stall:  # the station streams: stop each side in turn
        stop(station.pid)
        time.sleep(STALL_S)
        resume(station.pid)
        sim = _scamp_sim_of(station.pid)
        stop(sim)
        time.sleep(STALL_S)
        resume(sim)
    lines += station.stdout.readlines()
    return station.wait(60), "".join(lines), session_folder(lines)


def test_lockstep_gives_the_same_truth_and_summary_under_load_and_stalls(tmp_path) -> None:
    """Quiet and in-process, or beside two CPU hogs on a pty with each side stopped for
    300 ms: one truth log, one summary (the vehicle's own, in sim-summary.json, aside)."""
    code, text, quiet = _run(tmp_path / "quiet", stall=False)
    assert code == 0, text
    with _cpu_hogs(2):
        code, text, loaded = _run(tmp_path / "loaded", stall=True)
    assert code == 0, text
    truth = (quiet / "truth.jsonl").read_bytes()
    assert len(truth.splitlines()) > 4000  # the whole session, a line a tick
    assert (loaded / "truth.jsonl").read_bytes() == truth
    summaries = [json.loads((f / "summary.json").read_text()) for f in (quiet, loaded)]
    assert summaries[0]["clock"]["kind"] == "lockstep" and summaries[0]["seed"] == 0
    assert _without_wall_clock(summaries[1]) == _without_wall_clock(summaries[0])


async def test_the_seed_is_the_vehicles_and_another_gives_another_noisy_run(tmp_path) -> None:
    """--seed (the session's [sim] seed by default) seeds every random draw of the vehicle:
    the summary and the truth log say which; under tracking noise another seed measures
    other poses, and the same seed the same ones."""
    from dataclasses import replace

    from tests.session_helpers import run_session

    def noisy(session):  # park with a noisy tracker, without its Level 1 corrections
        return replace(session, level1=replace(session.level1, enabled=False))

    runs = [
        await run_session("park", tmp_path / str(k), ("--pose-noise-mm", "0.5"), edit=noisy,
                          seed=seed)
        for k, seed in enumerate((1, 2, 1))
    ]  # fmt: skip
    assert [r["seed"] for r in runs] == [1, 2, 1]
    header = json.loads((Path(runs[1]["folder"]) / "truth.jsonl").read_text().splitlines()[0])
    assert header["config"]["seed"] == 2
    finals = [r["final"]["position_m"] for r in runs]
    assert finals[0] == finals[2] != finals[1]


def test_asking_lockstep_of_a_vehicle_that_does_not_offer_it_is_one_line(tmp_path) -> None:
    with SimProcess("--time-scale", "4") as sim:  # no --lockstep
        station = subprocess.run(
            [sys.executable, "-m", "station", "run", "park", "--port", sim.port,
             "--clock", "lockstep", "--out", str(tmp_path)],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
    text = station.stdout + station.stderr
    assert "Traceback" not in text
    assert "does not offer lockstep (its HELLO_ACK flags bit 1 is clear)" in text
    folder = next(tmp_path.iterdir())  # kept, with what was said
    summary = json.loads((folder / "summary.json").read_text())
    assert "does not offer lockstep" in summary["error"]
    assert sum(f["msg"] == "HELLO_ACK" for f in frame_log.records(folder)) >= 1


def test_a_port_vehicle_that_offers_lockstep_is_engaged_and_let_go(tmp_path) -> None:
    """With --port the station meets the vehicle in real time, engages where HELLO_ACK
    offers lockstep, and at the end lets it go back to real time."""
    summary_file = tmp_path / "sim.json"
    with SimProcess("--lockstep", "--summary-json", str(summary_file), "--pendulum-tau", "0") as s:
        station = subprocess.run(
            [sys.executable, "-m", "station", "run", "park", "--port", s.port, "--out",
             str(tmp_path / "out")],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert station.returncode == 0, station.stdout + station.stderr
    vehicle = json.loads(summary_file.read_text())
    assert vehicle["lockstep"]["engagements"] == 1
    assert vehicle["lockstep"]["left"] == ["the station left lockstep"]
    folder = next((tmp_path / "out").iterdir())
    assert json.loads((folder / "summary.json").read_text())["clock"]["kind"] == "lockstep"


def test_a_fault_is_injected_on_a_simulator_started_apart(tmp_path) -> None:
    """Whether the vehicle is a simulator is what its HELLO_ACK says (flags bit 0), not
    whether the station started it: park-yaw-failure on a `scamp-sim --lockstep` started by
    hand fails its yaw props on time and Level 2 switches, as on the embedded vehicle (the
    session's own [sim] args given to it, so that it flies what the session file says)."""
    with SimProcess("--lockstep", "--pendulum-tau", "0") as sim:
        station = subprocess.run(
            [sys.executable, "-m", "station", "run", "park-yaw-failure", "--port", sim.port,
             "--out", str(tmp_path)],
            capture_output=True, text=True, timeout=180,
        )  # fmt: skip
    text = station.stdout + station.stderr
    assert station.returncode == 0, text
    assert "skipped" not in text
    summary = json.loads((next(tmp_path.iterdir()) / "summary.json").read_text())
    assert [f["prop"] for f in summary["faults"]] == [5, 6]
    assert summary["faults_not_injected"] == []
    assert len(summary["switches"]) == 1


async def test_lockstep_and_real_time_at_time_scale_1_land_together(tmp_path) -> None:
    """The same park, once lockstep and once paced at time scale 1 (real time, as on
    hardware): each parks within the session's 0.5 mm Level 1 tolerance, so the two land
    within 1 mm and 0.2 degrees of each other (truth); what they differ by is printed."""
    import numpy as np

    from tests.session_helpers import angle_deg, final_pose, run_session, truth

    lockstep = await run_session("park", tmp_path / "lockstep")
    paced = await run_session("park", tmp_path / "paced", time_scale=1)
    assert lockstep["clock"]["kind"] == "lockstep" and paced["clock"]["kind"] == "real-time"
    (p1, r1), (p2, r2) = final_pose(truth(lockstep)), final_pose(truth(paced))
    apart_mm = 1000 * float(np.linalg.norm(p1 - p2))
    apart_deg = angle_deg(r1.T @ r2)
    print(
        f"\npark, lockstep against real time x1: {1e6 * apart_mm:.1f} nm, {apart_deg:.5f} deg apart"
    )
    assert apart_mm <= 1.0
    assert apart_deg <= 0.2


def test_the_folder_keeps_the_session_as_flown_and_running_it_repeats_it(tmp_path) -> None:
    """session.toml in the folder has the --set values and the seed written in, so that
    `scamp-station run FOLDER/session.toml` flies the same session again; the summary names
    the versions of the station and the vehicle."""
    from scamp_cli import package_version

    def run(*args: str, out: Path) -> tuple[int, Path]:
        done = subprocess.run([sys.executable, "-m", "station", "run", *args, "--out", str(out)],
                              capture_output=True, text=True, timeout=120, check=False)  # fmt: skip
        assert done.returncode in (0, 1), done.stdout + done.stderr  # flown to its end
        return done.returncode, next(out.iterdir())

    code, first = run("park", "--seed", "5", "--set", "sim.pose_noise_mm=0.3", "--set",
                      "level1.enabled=false", out=tmp_path / "first")  # fmt: skip
    kept = (first / "session.toml").read_text()
    assert "pose_noise_mm = 0.3" in kept and "seed = 5" in kept
    code_again, again = run(str(first / "session.toml"), out=tmp_path / "again")
    assert code_again == code  # the same checks passed, or failed, again
    assert (again / "truth.jsonl").read_bytes() == (first / "truth.jsonl").read_bytes()
    summary = json.loads((first / "summary.json").read_text())
    assert summary["versions"] == {"station": package_version(), "vehicle": "SCAMPSIM"}
