"""The emulated vehicle in a signed session (scamp-sim --key): the handshake and the frames
of signed-vectors.jsonl as the vehicle takes them, and what it refuses."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import protocol as p
from firmware_sim import Emulator, EmulatorConfig
from protocol.framing import Direction

VECTORS = {
    v["name"]: v
    for v in (
        json.loads(line)
        for line in (Path(__file__).parent / "signed-vectors.jsonl").read_text().splitlines()
    )
}
SESSION = VECTORS["session"]
KEY = bytes.fromhex(SESSION["key"])
WIRE = {name: bytes.fromhex(v["wire"]) for name, v in VECTORS.items() if "wire" in v}


def _vehicle(**config: object) -> Emulator:
    emu = Emulator(EmulatorConfig(key=KEY, key_id=SESSION["key_id"], **config))  # type: ignore[arg-type]
    assert emu.signing is not None
    emu.signing._nonce = lambda n: bytes.fromhex(SESSION["vehicle_nonce"])  # the vectors'
    return emu


def _answer(emu: Emulator, wire: bytes, seconds: float = 0.1) -> list[p.Frame]:
    emu.receive(wire, emu.time_s)
    emu.run_until(emu.time_s + seconds)
    return p.Decoder().feed(emu.take_output())


def test_the_vehicle_answers_the_vectors_handshake_with_the_vectors_bytes() -> None:
    emu = _vehicle()
    emu.streams[p.MsgType.STATUS].period_ms = 0  # nothing before the answer
    emu.receive(WIRE["hello_signed"], 0.0)
    emu.run_until(0.1)
    assert emu.take_output() == WIRE["hello_ack_signed"]


def test_the_vehicle_takes_signed_frames_and_refuses_the_rest_without_effect() -> None:
    """Armed and commanded by the vectors' signed frames; the replay, the flipped tag, the
    unsigned and the reflected frames each counted in rx_bad_frames, unanswered, and none
    of them commanding anything."""
    emu = _vehicle()
    emu.streams[p.MsgType.STATUS].period_ms = 0
    _answer(emu, WIRE["hello_signed"])
    _answer(emu, WIRE["arm"])
    assert emu.mode is p.Mode.ARMED
    _answer(emu, WIRE["motor_cmd"])
    assert emu.commands == (20, -20, 0, 0, 0, 0)
    emu.commands = (0,) * 6
    for name in ("replayed_motor_cmd", "tag_bit_flipped", "unsigned_in_session", "reflected"):
        assert _answer(emu, WIRE[name]) == [], name
        assert emu.commands == (0,) * 6, name
    assert emu.counters.rx_bad_frames == 4 == emu.signing.auth_failures  # type: ignore[union-attr]
    _answer(emu, WIRE["motor_cmd_after_fails"])
    assert emu.commands == (20, -20, 0, 0, 0, 0)


def test_a_vehicle_without_the_key_denies_and_one_that_requires_signing_denies_plain_hello() -> (
    None
):
    emu = Emulator(EmulatorConfig())
    (ack,) = _answer(emu, WIRE["hello_signed"])
    assert p.decode(ack) == p.Ack(0, p.MsgType.HELLO_SIGNED, p.Result.DENIED)
    strict = _vehicle(require_signed=True)
    strict.streams[p.MsgType.STATUS].period_ms = 0
    (ack,) = _answer(strict, p.Hello().to_frame(0))
    assert p.decode(ack) == p.Ack(0, p.MsgType.HELLO, p.Result.DENIED)
    answers = _answer(strict, p.Arm(True).to_frame(1))
    assert [f for f in answers if f.type == p.MsgType.ACK] == []
    assert strict.mode is p.Mode.DISARMED and strict.counters.rx_bad_frames == 1


def test_a_strangers_hello_signed_mid_session_does_not_end_it() -> None:
    """A second HELLO_SIGNED (a replay of the first, say) opens a new handshake, but the
    running session's frames still command the vehicle, and its frames stay signed under
    the running session's key until a frame verifies under the new one."""
    emu = _vehicle()
    emu.streams[p.MsgType.STATUS].period_ms = 0
    _answer(emu, WIRE["hello_signed"])
    _answer(emu, WIRE["arm"])
    emu.signing._nonce = lambda n: bytes(range(8))  # type: ignore[union-attr]
    _answer(emu, WIRE["hello_signed"])  # replayed: the vehicle answers under a new key
    _answer(emu, WIRE["motor_cmd"])  # still the running session's
    assert emu.commands == (20, -20, 0, 0, 0, 0)
    session = p.session_key(
        KEY, bytes.fromhex(SESSION["station_nonce"]), bytes.fromhex(SESSION["vehicle_nonce"])
    )
    receiver = p.SignedReceiver(session, Direction.VEHICLE_TO_STATION)
    receiver.last = 0
    emu.streams[p.MsgType.STATUS] = type(emu.streams[p.MsgType.STATUS])(50, emu.time_s * 1000)
    frames = _answer(emu, b"", 0.1)
    assert frames and all(receiver.accept(f) is not None for f in frames)


def test_the_key_never_reaches_the_truth_log_or_the_summary(tmp_path) -> None:
    key_file = tmp_path / "k"
    key_file.write_text(KEY.hex() + "\n")
    key_file.chmod(0o600)
    truth, summary = tmp_path / "truth.jsonl", tmp_path / "summary.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "firmware_sim", "--key", str(key_file), "--truth-log", str(truth),
         "--summary-json", str(summary)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    proc.stdout.readline()
    proc.terminate()
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    for text in (truth.read_text(), summary.read_text(), err):
        assert KEY.hex() not in text and str(list(KEY)) not in text
    assert json.loads(truth.read_text().splitlines()[0])["config"]["key_id"] == 1


@pytest.mark.parametrize(
    ("setup", "words", "says"),
    [
        ("world", ["--key", "{k}"], "group or others can read the key file"),
        ("short", ["--key", "{k}"], "32 raw bytes or 64 hex characters"),
        ("ok", ["--require-signed"], "--require-signed needs --key FILE"),
        ("ok", ["--key", "{k}", "--require-signed", "--lockstep"], "offers no lockstep"),
        ("ok", ["--key", "{k}", "--key-id", "300"], "a key id is a whole number 0..255"),
    ],
)
def test_a_bad_key_is_one_line_and_exit_2(tmp_path, setup, words, says) -> None:
    key_file = tmp_path / "k"
    key_file.write_bytes(b"\x01" * (16 if setup == "short" else 32))
    key_file.chmod(0o644 if setup == "world" else 0o600)
    run = subprocess.run(
        [sys.executable, "-m", "firmware_sim", *(w.format(k=key_file) for w in words)],
        capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert run.returncode == 2 and says in run.stderr.strip().splitlines()[-1], run.stderr
    assert "\x01" not in run.stderr and "Traceback" not in run.stderr
    assert os.stat(key_file).st_size in (16, 32)
