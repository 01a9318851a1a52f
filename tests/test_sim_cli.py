"""scamp-sim's command line: clear errors, --strict as a referee, the truth log."""

import json
import signal
import subprocess
import sys

import pytest
import serial

import protocol as p
from station.runtime.sim_process import SimProcess

SIM = (sys.executable, "-m", "firmware_sim")


def _sim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*SIM, *args], capture_output=True, text=True, timeout=30)


def test_bad_option_is_one_clear_line() -> None:
    run = _sim("--time-scale", "0")
    assert run.returncode == 2
    assert "time_scale = 0: must be 1..255" in run.stderr
    assert "Traceback" not in run.stderr


def test_unwritable_truth_log_is_one_clear_line() -> None:
    run = _sim("--truth-log", "/nonexistent/dir/truth.jsonl")
    assert run.returncode == 2
    assert "argument --truth-log: /nonexistent/dir/truth.jsonl: no folder /nonexistent/dir" in (
        run.stderr
    )
    assert "Traceback" not in run.stderr


def test_strict_referee_fails_a_misbehaving_station(tmp_path) -> None:
    truth = tmp_path / "truth.jsonl"
    with SimProcess(
        "--strict", "--time-scale", "5", "--seed", "11", "--truth-log", str(truth)
    ) as sim:
        port = serial.Serial(sim.port, 9600, timeout=1)
        seq = p.SeqCounter()
        port.write(seq.frame(p.MotorCmd((5,) * 6))[1])  # not armed
        port.write(seq.frame(p.Hello())[1])
        assert port.read(64)  # the vehicle answers
        port.close()
    assert sim.returncode == 1
    assert "motor_cmd_not_armed" in sim.stderr
    lines = truth.read_text().splitlines()
    assert json.loads(lines[0])["config"]["seed"] == 11
    assert len(lines) > 5  # flushed at exit, one line a tick


def test_strict_referee_passes_a_clean_station() -> None:
    with SimProcess("--strict", "--time-scale", "5") as sim:
        port = serial.Serial(sim.port, 9600, timeout=1)
        seq = p.SeqCounter()
        port.write(seq.frame(p.Hello())[1])
        assert port.read(64)
        port.close()
    assert sim.returncode == 0, sim.stderr
    assert "no violations" in sim.stderr


def test_an_unwritable_summary_is_said_before_it_serves() -> None:
    run = _sim("--summary-json", "/nonexistent/dir/summary.json")
    assert run.returncode == 2
    assert "argument --summary-json: /nonexistent/dir/summary.json: no folder" in run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_or_sigterm_is_scamp_sims_usual_end(sig: int, tmp_path) -> None:
    """Serving until stopped is what scamp-sim does: SIGINT or SIGTERM ends it with exit 0,
    its summary written and its truth log whole, without a traceback."""
    summary, truth = tmp_path / "summary.json", tmp_path / "truth.jsonl"
    sim = subprocess.Popen(
        [*SIM, "--time-scale", "5", "--summary-json", str(summary), "--truth-log", str(truth)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert sim.stdout is not None
    announced = sim.stdout.readline()
    assert announced.startswith("pty: ")  # serving
    port = serial.Serial(announced.split(": ", 1)[1].strip(), 9600, timeout=1)
    port.write(p.SeqCounter().frame(p.Hello())[1])
    assert port.read(64)  # a station met it
    port.close()
    sim.send_signal(sig)
    _, err = sim.communicate(timeout=30)
    assert sim.returncode == 0, err
    assert "Traceback" not in err
    assert json.loads(summary.read_text())["ticks"] > 0
    lines = truth.read_text().splitlines()
    assert all(json.loads(line) for line in lines)


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--baud", "0"], "baud = 0"),
        (["--tick-hz", "0"], "tick_hz = 0"),
        (["--watchdog-ms", "70000"], "watchdog_ms = 70000"),
        (["--lag", "-1"], "lag_s = -1.0"),
        (["--lag", "nan"], "lag_s = nan"),
        (["--delay", "inf"], "delay_s = inf"),
        (["--pendulum-tau", "-1"], "pendulum_tau_s = -1.0"),
        (["--pose-noise-mm", "inf"], "pose_noise_mm = inf"),
        (["--pose-noise-deg", "-1"], "pose_noise_deg = -1.0"),
        (["--ber", "1"], "ber = 1.0"),
        (["--drop", "-0.5"], "drop = -0.5"),
        (["--seed", "x"], "argument --seed: 'x' is not a whole number"),
        (["--spin-ms", "x"], "argument --spin-ms: 'x' is not a number"),
        (["--log", "/nonexistent/dir/log"], "argument --log: /nonexistent/dir/log: no folder"),
        (["--link", "/nonexistent/dir/link"], "argument --link: /nonexistent/dir/link: no folder"),
    ],
)
def test_every_bad_option_is_one_line_and_exit_2(args: list[str], names: str) -> None:
    run = _sim(*args)
    assert run.returncode == 2, run.stderr
    (line,) = run.stderr.strip().splitlines()
    assert line.startswith("scamp-sim: ") and names in line
