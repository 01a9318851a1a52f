"""Signed sessions from the station (scamp-station run --key, [link] key, keygen): a session
flies signed on its embedded vehicle; a vehicle that will not or cannot sign is refused
before anything moves, in one line, exit 2; the key is never written anywhere."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from station.runtime import frame_log
from station.runtime.sim_process import SimProcess

ROOT = Path(__file__).resolve().parent.parent


def _station(*words: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "station", *words],
        capture_output=True, text=True, timeout=180, cwd=cwd,
    )  # fmt: skip


def _keygen(path: Path) -> bytes:
    made = _station("keygen", str(path))
    assert made.returncode == 0, made.stderr
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    text = path.read_text()
    assert text not in made.stdout + made.stderr
    return bytes.fromhex(text.strip())


def test_keygen_writes_a_key_only_its_owner_reads_and_never_over_another(tmp_path) -> None:
    key = _keygen(tmp_path / "k")
    assert len(key) == 32
    again = _station("keygen", str(tmp_path / "k"))
    assert again.returncode == 2 and "exists already" in again.stderr
    assert bytes.fromhex((tmp_path / "k").read_text().strip()) == key


def test_a_session_flies_signed_on_its_embedded_vehicle_and_the_key_is_nowhere(tmp_path) -> None:
    """park with --key: the embedded vehicle gets the same key file; every frame either way
    is signed (the frame log's first is HELLO_SIGNED, every MOTOR_CMD 17 bytes long in
    session.mcap's wire channel is not read here: the vehicle counts no refusal), and no
    file of the folder holds the key."""
    key = _keygen(tmp_path / "k")
    run = _station("run", "park", "--key", str(tmp_path / "k"), "--out", str(tmp_path / "out"))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "auth_failures 0" in run.stdout and "vehicle_rx_bad_frames 0" in run.stdout
    (folder,) = (tmp_path / "out").iterdir()
    frames = list(frame_log.records(folder))
    assert frames[0]["msg"] == "HELLO_SIGNED" and frames[0]["key_id"] == 1
    assert any(f["msg"] == "HELLO_ACK_SIGNED" for f in frames)
    for path in folder.iterdir():
        data = path.read_bytes()
        assert key not in data and key.hex().encode() not in data, path.name
    assert key.hex() not in run.stdout + run.stderr


@pytest.mark.parametrize(
    ("vehicle", "says"),
    [
        ("other key", "does not verify under key id 1"),
        ("no key", "(ACK DENIED): it does not hold that key"),
    ],
)
def test_a_vehicle_that_does_not_sign_with_this_key_is_refused_before_anything_moves(
    tmp_path, vehicle: str, says: str
) -> None:
    _keygen(tmp_path / "mine")
    _keygen(tmp_path / "theirs")
    words = ["--key", str(tmp_path / "theirs")] if vehicle == "other key" else []
    truth = tmp_path / "truth.jsonl"
    with SimProcess("--time-scale", "4", "--truth-log", str(truth), *words) as sim:
        run = _station("run", "park", "--port", sim.port, "--key", str(tmp_path / "mine"),
                       "--out", str(tmp_path / "out"))  # fmt: skip
    lines = (run.stdout + run.stderr).strip().splitlines()
    assert run.returncode == 2, lines
    assert "Traceback" not in run.stderr
    assert any(says in line for line in lines), lines
    ticks = [json.loads(x) for x in truth.read_text().splitlines()[1:]]
    assert all(t["mode"] == "DISARMED" and t["cmd"] == [0] * 6 for t in ticks)


def test_a_key_file_others_can_read_is_one_line_and_nothing_starts(tmp_path) -> None:
    key = tmp_path / "k"
    key.write_text(os.urandom(32).hex())
    key.chmod(0o644)
    run = _station("run", "park", "--key", str(key), "--out", str(tmp_path / "out"))
    assert run.returncode == 2
    assert "group or others can read the key file" in run.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_session_file_names_its_key_and_its_copy_keeps_the_path(tmp_path) -> None:
    """[link] key = "k" (beside the session file): the session flies signed, and the
    folder's session.toml says where the key is, not what it is."""
    key = _keygen(tmp_path / "k")
    park = (ROOT / "station" / "bundled" / "sessions" / "park.toml").read_text()
    (tmp_path / "park.toml").write_text(park + '\n[link]\nkey = "k"\n')
    run = _station("run", str(tmp_path / "park.toml"), "--out", str(tmp_path / "out"))
    assert run.returncode == 0, run.stdout + run.stderr
    (folder,) = (tmp_path / "out").iterdir()
    kept = (folder / "session.toml").read_text()
    assert str(tmp_path / "k") in kept and key.hex() not in kept
    assert next(frame_log.records(folder))["msg"] == "HELLO_SIGNED"


def test_watch_and_identify_take_the_key_too(tmp_path) -> None:
    """watch --key on its embedded vehicle (given the same key) reads a signed session's
    STATUS; identify --key measures its embedded vehicle signed."""
    _keygen(tmp_path / "k")
    watch = _station("watch", "--key", str(tmp_path / "k"), "--seconds", "1", "--time-scale", "4")
    assert watch.returncode == 0, watch.stderr
    assert "DISARMED" in watch.stdout and "auth_failures 0" in watch.stdout
    identify = _station("identify", "--key", str(tmp_path / "k"), "--out", str(tmp_path / "v.toml"))
    assert identify.returncode == 0, identify.stdout + identify.stderr
    assert (tmp_path / "v.toml").is_file()


def test_someone_else_on_the_line_is_refused_and_said_in_real_time(tmp_path) -> None:
    """A real-time signed session (park on a scamp-sim started apart, time scale 4) while a
    third party writes frames onto the same pty: three MOTOR_CMDs at full thrust and an ARM
    of its own making, signed-looking with a tag it guessed. The vehicle refuses each (none
    commands anything: the truth never shows the intruder's thrust), counts the four, and the
    station says in one line that someone else is on the line. (How well the session parks
    in real time on a loaded machine is not this test's to judge: it flies the leg alone,
    Level 1 off, where a starved machine made its corrections run to 90 s.)"""
    from protocol import MotorCmd, encode
    from tests.session_helpers import station_run_to_first_leg

    key = tmp_path / "k"
    _keygen(key)
    truth = tmp_path / "truth.jsonl"
    sim_words = ("--time-scale", "4", "--pendulum-tau", "0", "--truth-log", str(truth))
    with SimProcess(*sim_words, "--key", str(key)) as sim:
        station, lines = station_run_to_first_leg(
            "park", "--port", sim.port, "--key", str(key), "--out", str(tmp_path / "out"),
            "--set", "level1.enabled=false",  # the leg alone: no corrections chased in real time
        )  # fmt: skip
        intruder = os.open(sim.port, os.O_WRONLY | os.O_NOCTTY)
        try:
            for seq in range(3):
                os.write(intruder, encode(seq, 0x10, MotorCmd((127,) * 6).pack() + b"\0" * 4))
            os.write(intruder, encode(3, 0x02, b"\x00" + b"\1\2\3\4"))
        finally:
            os.close(intruder)
        assert station.stdout is not None
        lines += station.stdout.readlines()
        station.wait(180)
    text = "".join(lines)
    assert station.returncode in (0, 1), text
    said = [ln for ln in lines if "someone else is on the line" in ln]
    assert len(said) == 1, text
    assert "vehicle_rx_bad_frames 4" in text, text
    ticks = [json.loads(x) for x in truth.read_text().splitlines()[1:]]
    assert ticks and not any(t["cmd"] == [127] * 6 for t in ticks)
