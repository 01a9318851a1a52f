"""Session files: every bundled one loads; a bad one gets one line naming the key."""

import subprocess
import sys
from pathlib import Path

import pytest

from station.session.spec.config import SessionError, load

SESSIONS = Path(__file__).resolve().parent.parent / "station" / "bundled" / "sessions"


@pytest.mark.parametrize("path", sorted(SESSIONS.glob("*.toml")), ids=lambda p: p.stem)
def test_bundled_sessions_load(path: Path) -> None:
    s = load(path)
    assert s.maneuvers and s.checks


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[[maneuver]]\nscript = 'park-a'\ngamma = [0,0,0,0,0.05,0]\ntf = 'ten'\n",
            "maneuver[1].tf: must be a number, got 'ten'",
        ),
        ("[[maneuver]]\nscript = 'warp'\ngamma = [0,0,0,0,0,0]\n", "maneuver[1].script: unknown"),
        ("[[maneuver]]\ngamma = [0,0,0]\n", "maneuver[1].gamma: must be a list of 6 numbers"),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[vehicle]\nbaud = -1\n",
            "vehicle.baud: must be a positive number",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[[fault]]\nat = 1\nprop = 9\nkind = 'DEAD'\n",
            "fault[1].prop: must be 1..6",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[[fault]]\nat = 1\nprop = 2\nkind = 'MELT'\n",
            "fault[1].kind: must be DEAD, STUCK, WEAK or RECOVER",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[[check]]\nkind = 'position_error_mm'\n",
            "check[1].max: is required",
        ),
        ("[[maneuver]]\ngamma = [0,0,0,0,0,0]\ncolour = 'red'\n", "colour: is not a key"),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[[fault]]\nat = 1\nprop = 2\nkind = 'WEAK'\n",
            "fault[1].value: WEAK needs the thrust left, 0..100 (%), got None",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[[fault]]\nat = 1\nprop = 2\nkind = 'WEAK'"
            "\nvalue = 150\n",
            "fault[1].value: WEAK needs the thrust left, 0..100 (%), got 150",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[[fault]]\nat = 1\nprop = 2\nkind = 'STUCK'"
            "\nvalue = 200\n",
            "fault[1].value: STUCK needs the speed held, -128..127, got 200",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[[fault]]\nat = 1\nprop = 2\nkind = 'DEAD'"
            "\nvalue = 3\n",
            "fault[1].value: DEAD takes no value, got 3",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[[fault]]\nat = 1e9\nprop = 2\nkind = 'DEAD'\n",
            "fault[1].at: must be 0..3600 s after the first leg, got 1000000000.0",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\ntf = inf\n",
            "maneuver[1].tf: must be a finite number, got inf",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[level1]\nmax_corrections = -1\n",
            "level1.max_corrections: must be 0..100, got -1",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[[fault]]\nat = 1\nprops = [5, 5]\n"
            "kind = 'DEAD'\n",
            "fault[1].props: names a prop twice",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[vehicle]\nstream_hz = 100\n",
            "vehicle.stream_hz: 100 Hz needs 1300 bytes/s; at 9600 baud the line carries 960: "
            "at most 71.6 Hz",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[vehicle]\nstatus_ms = 20\npose_ms = 20\n",
            "vehicle.status_ms/pose_ms: STATUS every 20 ms and POSE every 20 ms need 2800 "
            "bytes/s from the vehicle; at 9600 baud the line carries 960",
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[level1]\npose_samples = 0\n",
            'level1.pose_samples: must be "auto" or 1..50, got 0',
        ),
        (
            "[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[level1]\npose_samples = 2.5\n",
            'level1.pose_samples: must be "auto" or 1..50, got 2.5',
        ),
        ("authority = 'A1,Q4'\n[[maneuver]]\ngamma = [0,0,0,0,0,0]\n", "authority: authority"),
        ("name = 'x'\n", "maneuver: a session needs at least one"),
        ("[[maneuver]\n", "not valid TOML"),
    ],
)
def test_bad_session_files_name_the_key(tmp_path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SessionError) as err:
        load(path)
    assert message in str(err.value)
    assert str(err.value).startswith("bad.toml: ") or "cannot read" in str(err.value)


@pytest.mark.parametrize(("given", "samples"), [("", 1), ('"auto"', None), ("12", 12)])
def test_pose_samples_is_a_number_or_auto(tmp_path, given: str, samples: int | None) -> None:
    """[level1] pose_samples: 1 unless given; "auto" is None (as many as the noise needs)."""
    path = tmp_path / "s.toml"
    line = f"pose_samples = {given}\n" if given else ""
    path.write_text(f"[[maneuver]]\ngamma = [0,0,0,0,0,0]\n[level1]\n{line}")
    assert load(path).level1.pose_samples == samples


def test_run_cli_bad_file_is_one_line(tmp_path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[[maneuver]]\ngamma = [0,0,0,0,0,0]\ntf = -3\n")
    run = subprocess.run(
        [sys.executable, "-m", "station", "run", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 2
    assert run.stderr.strip() == (
        "scamp-station run: bad.toml: maneuver[1].tf: must be a positive number, got -3"
    )
    missing = subprocess.run(
        [sys.executable, "-m", "station", "run", "nowhere.toml"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert missing.returncode == 2 and "no such session file" in missing.stderr


def _station(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "station", *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=cwd,
    )


def test_run_cli_port_it_cannot_open_is_one_line_and_no_folder(tmp_path) -> None:
    run = _station("run", "park", "--port", "/dev/does-not-exist", "--out", "out", cwd=tmp_path)
    assert run.returncode == 2
    assert run.stderr.strip() == (
        "scamp-station: cannot open /dev/does-not-exist: No such file or directory"
    )
    assert run.stdout == ""
    assert not any((tmp_path / "out").glob("*")), "a session that never started left a folder"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("run", "park", "--time-scale", "0"), "argument --time-scale: 0 must be 1..255"),
        (("demo", "--time-scale", "256"), "argument --time-scale: 256 must be 1..255"),
        (("demo", "--jobs", "0"), "argument --jobs: 0 must be 1 or more"),
        (("run", "park", "--time-scale", "fast"), "argument --time-scale: 'fast' is not a whole"),
    ],
)
def test_run_and_demo_options_out_of_range_are_one_line(tmp_path, args, message) -> None:
    run = _station(*args, cwd=tmp_path)
    assert run.returncode == 2
    assert len(run.stderr.strip().splitlines()) == 1 and message in run.stderr, run.stderr
    assert not (tmp_path / "results").exists()
