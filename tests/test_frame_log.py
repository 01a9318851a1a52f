"""frames.bin: what the link writes of each frame reads back as the same message, with its
direction, SEQ and times; an undecodable frame keeps its bytes and its error; a file a
crash cut off reads up to its last whole record; `show --frames` prints the records."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import protocol as p
from station.runtime import frame_log
from station.runtime.frame_log import FrameLog

ROOT = Path(__file__).resolve().parent.parent

# every frame of the spec's test vectors, typed where it decodes
VECTOR_FRAMES = [
    p.Frame(f["seq"], f["type"], bytes.fromhex(f["payload"]))
    for line in (ROOT / "tests" / "vectors.jsonl").read_text().splitlines()
    for f in json.loads(line)["frames"]
]


def _as_logged(frame: p.Frame) -> p.Message | p.Undecodable:
    try:
        return p.decode(frame)
    except p.ProtocolError as err:
        return p.Undecodable(frame, err)


def test_the_vectors_frames_read_back_as_the_messages_written(tmp_path) -> None:
    path = tmp_path / "frames.bin"
    log = FrameLog(path)
    written = []
    for k, frame in enumerate(VECTOR_FRAMES):
        message = _as_logged(frame)
        direction = "tx" if k % 2 else "rx"
        log.write(direction, frame.seq, message, 0.02 * k, frame.payload)
        written.append((direction, frame.seq, message, 0.02 * k))
    log.close()
    contents = frame_log.read(path)
    assert not contents.cut_off
    back = [(f.direction, f.seq, f.message, f.vehicle_t) for f in contents.frames]
    assert [m for _, _, m, _ in back if isinstance(m, p.Message)] == [
        m for _, _, m, _ in written if isinstance(m, p.Message)
    ]
    assert [(d, s, frame_log.describe(m), t) for d, s, m, t in back] == [
        (d, s, frame_log.describe(m), t) for d, s, m, t in written
    ]  # an undecodable one: its bytes and its error's words
    assert any(isinstance(m, p.Undecodable) for _, _, m, _ in written)  # both kinds tried
    assert any(isinstance(m, p.Message) for _, _, m, _ in written)


def _old_json_line(direction: str, seq: int | None, message, vehicle_t: float) -> dict:
    """The record frames.jsonl held for a frame before frames.bin (its writer, less the
    wall clock): what `show --frames` must still print."""
    record: dict[str, object] = {"vehicle_t": round(vehicle_t, 4), "dir": direction, "seq": seq}
    described = frame_log.describe(message)
    name = str(described["msg"])
    for key, value in described.items():
        record[f"{name.lower()}_{key}" if key in record or key == "wall" else key] = value
    return json.loads(json.dumps(record, default=list))


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["tx", "rx"]),
            st.one_of(st.none(), st.integers(0, 255)),
            st.sampled_from(sorted(p.MESSAGE_CLASSES)),
            st.binary(max_size=p.MAX_PAYLOAD),
            st.floats(0, 1e5, allow_nan=False),
        ),
        max_size=30,
    )
)
def test_any_frame_reads_back_as_it_was_taken(tmp_path_factory, frames) -> None:
    """Whatever the payload (most of these would not decode), the record read back is the
    one the old JSON lines held: the same message or the same error, and the same times."""
    path = tmp_path_factory.mktemp("log") / "frames.bin"
    log = FrameLog(path)
    expected = []
    for direction, seq, type_, payload, vt in frames:
        message = _as_logged(p.Frame(seq or 0, type_, payload))
        log.write(direction, seq, message, vt, payload)
        expected.append(_old_json_line(direction, seq, message, vt))
    log.close()
    got = [json.loads(json.dumps(r, default=list)) for r in frame_log.records(path)]
    for r in got:
        del r["wall"]
    assert got == expected


def test_a_log_a_crash_cut_off_reads_up_to_its_last_whole_record(tmp_path) -> None:
    path = tmp_path / "frames.bin"
    log = FrameLog(path)
    for k in range(10):
        log.write("tx", k, p.MotorCmd((k,) * 6), 0.02 * k, p.MotorCmd((k,) * 6).pack())
    log.close()
    data = path.read_bytes()
    size = (len(data) - len(frame_log.MAGIC)) // 10  # ten records of one size
    whole = {len(frame_log.MAGIC) + k * size for k in range(11)}
    for cut in range(len(data) + 1):
        path.write_bytes(data[:cut])
        contents = frame_log.read(path)
        assert [f.message for f in contents.frames] == [
            p.MotorCmd((k,) * 6) for k in range(len(contents.frames))
        ]
        assert contents.cut_off == (cut not in whole and cut > 0)
        assert len(contents.frames) == max(0, cut - len(frame_log.MAGIC)) // size
    path.write_bytes(b"not a frame log")
    with pytest.raises(frame_log.FrameLogError, match="is not a SCAMP frame log"):
        frame_log.read(path)
    damaged = bytearray(data)
    damaged[len(frame_log.MAGIC) + size + 20] = 200  # the second record's length byte
    path.write_bytes(bytes(damaged))
    with pytest.raises(frame_log.FrameLogError, match="record 2 is not a frame's"):
        frame_log.read(path)


def test_a_write_the_disk_refuses_stops_the_log_with_every_record_before_it(tmp_path) -> None:
    """/dev/full refuses every write: the log says so once, and writes nothing more."""
    failed = []
    log = FrameLog("/dev/full", lambda name, err: failed.append((name, err.errno)))
    log.write("tx", 0, p.Heartbeat(), 0.0, b"")
    log.write("tx", 1, p.Heartbeat(), 0.1, b"")
    assert failed == [("full", 28)]


def test_show_frames_prints_each_record_as_a_json_line(tmp_path) -> None:
    log = FrameLog(tmp_path / "frames.bin")
    log.write("tx", 3, p.Arm(True), 1.25, p.Arm(True).pack())
    log.write("rx", 7, p.Ack(3, p.Result.OK), 1.2612, p.Ack(3, p.Result.OK).pack())
    log.close()
    shown = subprocess.run(
        [sys.executable, "-m", "station", "show", str(tmp_path), "--frames"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert shown.returncode == 0, shown.stderr
    records = [json.loads(line) for line in shown.stdout.splitlines()]
    for r in records:
        del r["wall"]
    assert records == [
        {"vehicle_t": 1.25, "dir": "tx", "seq": 3, "msg": "ARM", "arm": True},
        {
            "vehicle_t": 1.2612,
            "dir": "rx",
            "seq": 7,
            "msg": "ACK",
            "ack_seq": 3,
            "type": 0,
            "result": "OK",
        },
    ]
    missing = subprocess.run(
        [sys.executable, "-m", "station", "show", str(tmp_path / "nowhere"), "--frames"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert missing.returncode == 2
    assert missing.stderr.count("\n") == 1 and "has no frames.bin" in missing.stderr


def test_show_frames_prints_an_older_folders_frames_jsonl_as_it_is(tmp_path) -> None:
    line = '{"wall": 1.5, "vehicle_t": 0.0, "dir": "tx", "seq": 0, "msg": "HELLO"}\n'
    (tmp_path / "frames.jsonl").write_text(line * 2)
    shown = subprocess.run(
        [sys.executable, "-m", "station", "show", str(tmp_path), "--frames"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert shown.returncode == 0 and shown.stdout == line * 2, shown.stderr
