"""Bad input, the class and not the case: every number a user gives is checked where it is
parsed (finite, in range, the option named), and every path (there, a folder or not,
writable, text), for every console script: exit 2 and one line naming what is wrong, never
"internal error", and nothing started first (identify checked its --out after a flight)."""

from __future__ import annotations

import pytest

from conformance.cli import main as conformance_main
from firmware_sim.cli import main as sim_main
from station.commands.main import main as station_main

NOT_TEXT = "/bin/sh"  # a file that is not text
A_FOLDER = "/"
NO_FOLDER = "/no/such/folder/x"

STATION = [
    (["plan", "yaw", "--eps", "nan"], "--eps"),
    (["plan", "yaw", "--eps", "inf"], "--eps"),
    (["plan", "yaw", "--eps", "1e400"], "--eps"),
    (["plan", "yaw", "--eps", "0"], "--eps"),
    (["plan", "yaw", "--eps", "2"], "--eps"),
    (["plan", "yaw", "--M", "nan"], "--M"),
    (["plan", "yaw", "--tf", "-3"], "--tf"),
    (["plan", "yaw", "--legs", "0"], "--legs"),
    (["plan", "yaw", "--rate", "0"], "--rate"),
    (["plan", "yaw", "--rate", "nan"], "--rate"),
    (["plan", "general", "--gamma", "0,0,0,0,nan,0"], "--gamma"),
    (["plan", "yaw", "--samples", NO_FOLDER], "--samples"),
    (["plan", "yaw", "--samples", A_FOLDER], "--samples"),
    (["plan", "yaw", "--plot", A_FOLDER], "--plot"),
    (["figures", NOT_TEXT], "folder"),
    (["figures", "/proc/no-such"], "folder"),
    (["accuracy", "--plot", NO_FOLDER], "--plot"),
    (["accuracy", "--plot", A_FOLDER], "--plot"),
    (["run", "park", "--seed", "-1"], "--seed"),
    (["run", "park", "--seed", str(2**40)], "--seed"),
    (["run", "park", "--seed", "abc"], "--seed"),
    (["run", "park", "--foxglove", "70000"], "--foxglove"),
    (["run", "park", "--out", NOT_TEXT], "--out"),
    (["run", NOT_TEXT], "not a text file"),
    (["run", A_FOLDER], "/"),
    (["run", "park", "--set", "current.mm_s=[nan,0,0]"], "current.mm_s"),
    (["run", "park", "--set", "sim.ber=nan"], "sim.ber"),
    (["run", "park", "--set", "maneuver[1].eps=1e308"], "maneuver[1].eps"),
    (["run", "park", "--set", "vehicle.lag=-1"], "vehicle.lag"),
    (["campaign", "tank-experiment", "--limit", "0"], "--limit"),
    (["campaign", "tank-experiment", "--workers", "-1"], "--workers"),
    (["campaign", "tank-experiment", "--scheduler", "nothing://x"], "--scheduler"),
    (["campaign", NOT_TEXT], "not a text file"),
    (["identify", "--out", A_FOLDER], "--out"),
    (["identify", "--out", NO_FOLDER], "--out"),
    (["identify", "--out", "/proc/version"], "--out"),
    (["identify", "--sim", "'unclosed"], "--sim"),
    (["watch", "--seconds", "nan"], "--seconds"),
    (["watch", "--every", "0"], "--every"),
    (["watch", "--pose-ms", "-5"], "--pose-ms"),
    (["watch", "--status-ms", "99999999"], "--status-ms"),
    (["watch", "--time-scale", "0"], "--time-scale"),
    (["demo", "--jobs", "0"], "--jobs"),
    (["conformance-demo", "--time-scale", "300"], "--time-scale"),
    (["show", "/no/such/session"], "/no/such/session"),
    (["run", "park", "--port", "sim://?arg=--seed&arg=1"], "lockstep only"),
    (["run", "park", "--port", "sim://?arg=--lockstep&arg=--bogus"], "--bogus"),
    (["run", "park", "--port", "sim://?warp=1"], "unknown option 'warp'"),
]

SIM = [
    (["--lag", "nan"], "lag"),
    (["--delay", "inf"], "delay"),
    (["--pendulum-tau", "nan"], "pendulum"),
    (["--ber", "2"], "ber"),
    (["--drop", "-1"], "drop"),
    (["--seed", "-5"], "--seed"),
    (["--spin-ms", "nan"], "--spin-ms"),
    (["--time-scale", "0"], "time"),
    (["--truth-log", A_FOLDER], "--truth-log"),
    (["--summary-json", NO_FOLDER], "--summary-json"),
    (["--log", A_FOLDER], "--log"),
    (["--link", NO_FOLDER], "--link"),
    (["--prop-profile", "/no/such/profile.toml"], "--prop-profile"),
    (["--prop-profile", NOT_TEXT], "--prop-profile"),
    (["--pose-noise-mm", "nan"], "noise"),
]


def _one_line(main, argv: list[str], capsys) -> str:
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    assert code == 2, (argv, out, err)
    text = (out + err).strip()
    assert len(text.splitlines()) == 1, (argv, text)
    assert "internal error" not in text and "Traceback" not in text, (argv, text)
    return text


@pytest.mark.parametrize(("argv", "names"), STATION, ids=[" ".join(a) for a, _ in STATION])
def test_scamp_station_refuses_bad_input_in_one_line(argv, names, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing it might write lands in the checkout
    assert names in _one_line(station_main, argv, capsys)


@pytest.mark.parametrize(("argv", "names"), SIM, ids=[" ".join(a) for a, _ in SIM])
def test_scamp_sim_refuses_bad_input_in_one_line(argv, names, capsys):
    assert names in _one_line(sim_main, argv, capsys)


@pytest.mark.parametrize("argv", [["--baud", "0", "/dev/null"], ["--baud", "x", "/dev/null"]])
def test_scamp_conformance_refuses_bad_input_in_one_line(argv, capsys):
    assert "--baud" in _one_line(conformance_main, argv, capsys)
