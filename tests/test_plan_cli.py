"""scamp-station plan / figures / accuracy as a user runs them."""

import csv
import json
import math
import subprocess
import sys

import pytest


def station(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "station", *args], capture_output=True, text=True, timeout=120
    )


def test_plan_yaw_json_has_the_papers_numbers() -> None:
    run = station(
        "plan",
        "yaw",
        "--eps",
        "0.1",
        "--gamma",
        "0,0,0.2,0,0,0",
        "--tf",
        "22",
        "--M",
        "10",
        "--json",
    )
    assert run.returncode == 0, run.stderr
    d = json.loads(run.stdout)
    assert d["T"] == pytest.approx(2.0) and d["omega"] == pytest.approx(math.pi)
    assert d["amplitudes"]["alpha2"] == pytest.approx(0.08, abs=5e-4)
    assert -d["amplitudes"]["alpha1"] == pytest.approx(0.08, abs=5e-4)
    assert len(d["gamma_final"]) == 6 and d["error"] > 0


def test_plan_refine_reaches_1e_9() -> None:
    d = json.loads(station("plan", "park-a", "--refine", "--json").stdout)
    assert d["error"] < 1e-9 and d["newton_steps"] <= 15


def test_plan_text_reports_segments_commands_and_quantization() -> None:
    run = station("plan", "park-a")
    assert run.returncode == 0
    for words in (
        "T = 2 s",
        "segments:",
        "alpha4 = +0.04768",
        "8-bit commands:",
        "(fits)",
        "gamma(t_f), exact flow",
        "8-bit quantization at 50 Hz",
    ):
        assert words in run.stdout, words


def test_general_synthesizer_from_the_cli() -> None:
    d = json.loads(
        station(
            "plan",
            "general",
            "--authority",
            "b",
            "--gamma",
            "0.05,0,0,0,0.03,0",
            "--tf",
            "30",
            "--stretch",
            "--json",
        ).stdout
    )
    assert d["error"] < 1e-9
    assert d["controllability"] == "double-bracket system"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plan", "general", "--authority", "A1,A4"], "never reach A2, A3, A5, A6"),
        (["plan", "yaw", "--M", "2"], "M = 2 is below 1/(pi eps)"),
        (["plan", "yaw", "--gamma", "0,0,5,0,0,0"], "too far from the identity"),
        (["plan", "park-b"], "saturates prop 3 at t = "),
        (["plan", "yaw", "--gamma", "1,2"], "gamma must be 6 numbers"),
        (["plan", "yaw", "--authority", "a"], "--authority goes with 'general'"),
    ],
)
def test_bad_input_is_one_line_exit_2(args, message) -> None:
    run = station(*args)
    assert run.returncode == 2
    assert message in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert "Traceback" not in run.stderr


def test_stretch_makes_park_b_fit(tmp_path) -> None:
    d = json.loads(station("plan", "park-b", "--stretch", "--json").stdout)
    assert d["commands"]["fits"] and d["t_f"] > 16 * 3.6
    assert any("stretched" in n for n in d["notes"])


def test_samples_csv(tmp_path) -> None:
    path = tmp_path / "yaw.csv"
    run = station("plan", "yaw", "--samples", str(path), "--rate", "20")
    assert run.returncode == 0
    # it says what it wrote
    assert run.stderr.strip() == (
        f"wrote 441 samples of t, u1..u6 (the controls, before the prop mixing) at 20 Hz, "
        f"t = 0 .. 22 s, to {path}"
    )
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["t", "u1", "u2", "u3", "u4", "u5", "u6"]
    assert len(rows) == 1 + 22 * 20 + 1
    peak = max(abs(float(r[2])) for r in rows[1:])
    assert peak == pytest.approx(0.0798 * math.pi, rel=1e-3)  # pitch, alpha2 * omega


def test_figures_and_accuracy(tmp_path) -> None:
    run = station("figures", str(tmp_path))
    assert run.returncode == 0
    for n in range(3, 9):
        png = tmp_path / f"figure{n}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    plot = tmp_path / "accuracy.png"
    run = station("accuracy", "--plot", str(plot))
    assert "slope: (a) 2.0" in run.stdout and "(b) 3.0" in run.stdout
    assert plot.exists()
    assert station("plan", "yaw", "--plot", str(tmp_path / "yaw.png")).returncode == 0
