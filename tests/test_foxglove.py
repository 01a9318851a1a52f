"""session.mcap and the live view, read back as a Foxglove user would get them: the mcap
reader on the file, a WebSocket client (Foxglove's protocol) on the live server."""

from __future__ import annotations

import json
import os
import re
import signal
import struct
import time
from pathlib import Path

import pytest
import websockets.sync.client
from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

import protocol as p
from station.runtime import frame_log
from station.session.records.foxglove_record import TOPICS
from station.session.records.live_view import LiveView
from tests.session_helpers import run_session, station_process, truth


def read_mcap(path: Path) -> dict[str, list[Message]]:
    """Every message of a whole session.mcap, by topic, in the order written."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        out: dict[str, list[Message]] = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append(message)
    return out


def start_ns(path: Path) -> int:
    """Where vehicle time 0 falls in session.mcap's log times (its `session` metadata)."""
    with open(path, "rb") as f:
        (session,) = [m for m in make_reader(f).iter_metadata() if m.name == "session"]
    return int(session.metadata["start_unix_ns"])


def frames(folder: Path) -> list[dict]:
    return list(frame_log.records(folder))


@pytest.mark.asyncio
async def test_session_mcap_has_every_frame_pose_and_event_at_its_vehicle_time(tmp_path) -> None:
    result = await run_session("park-yaw-failure", tmp_path)
    folder = Path(result["folder"])
    by_topic = read_mcap(folder / "session.mcap")
    assert set(by_topic) == set(TOPICS)
    logged = frames(folder)
    zero = start_ns(folder / "session.mcap")

    # every frame on the wire, in order, at the frame log's vehicle time, with its bytes
    wire = by_topic["/wire"]
    assert len(wire) == len(logged)
    for message, line in zip(wire, logged, strict=True):
        record = json.loads(message.data)
        assert (record["dir"], record["type"]) == (line["dir"], line["msg"])
        assert record["seq"] == line["seq"]
        assert (message.log_time - zero) / 1e9 == pytest.approx(line["vehicle_t"], abs=6e-5)
        assert record["vehicle_t"] == pytest.approx(line["vehicle_t"], abs=6e-5)  # its 4 places
        (frame,) = p.Decoder().feed(bytes.fromhex(_hex(record["data"])))
        assert p.MsgType(frame.type).name == line["msg"]

    def count(direction: str, name: str) -> int:
        return sum(1 for line in logged if line["dir"] == direction and line["msg"] == name)

    assert len(by_topic["/commands"]) == count("tx", "MOTOR_CMD") > 100
    assert len(by_topic["/status"]) == count("rx", "STATUS")
    poses = [line for line in logged if line["dir"] == "rx" and line["msg"] == "POSE"]
    assert len(by_topic["/pose/measured"]) == len(poses) == len(by_topic["/scene"])
    # a POSE is logged at the vehicle's own stamp
    stamps = sorted(m.log_time for m in by_topic["/pose/measured"])
    assert stamps == sorted(zero + round(line["time_ms"] * 1e6) for line in poses)
    # the commands as sent
    sent = [line["commands"] for line in logged if line["msg"] == "MOTOR_CMD"]
    got = [json.loads(m.data)["cmd"] for m in by_topic["/commands"]]
    assert got == sent

    # the true pose from the truth log, over the vehicle's whole run
    records = truth(result)
    true_times = [(m.log_time - zero) / 1e9 for m in by_topic["/pose/true"]]
    assert len(true_times) > len(poses)
    assert true_times[-1] == pytest.approx(records[-1]["t"], abs=1e-6)
    tf_children = {_child(m.data) for m in by_topic["/tf"]}
    assert tf_children == {"vehicle", "vehicle_true", "target"}

    # the events: the fault, Level 2, each at its vehicle time
    events = [m.data for m in by_topic["/log"]]
    assert any(b"injecting" in e for e in events)
    (switch,) = result["switches"]
    level2 = next(m for m in by_topic["/log"] if b"Level 2" in m.data)
    assert (level2.log_time - zero) / 1e9 == pytest.approx(switch["time_s"], abs=1e-3)
    assert f"t={switch['time_s']:7.2f}s Level 2".encode() in level2.data


@pytest.mark.asyncio
async def test_session_mcap_says_when_what_and_on_what_it_was_flown(tmp_path) -> None:
    """Log times are the day it was flown (not 1970): the session's wall-clock start plus
    its vehicle time; the metadata names the session, its file, seed and versions and the
    vehicle's HELLO_ACK; session.toml as flown is attached."""
    import time

    before = time.time_ns()
    result = await run_session("park", tmp_path)
    folder = Path(result["folder"])
    path = folder / "session.mcap"
    with open(path, "rb") as f:
        reader = make_reader(f)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = {a.name: a for a in reader.iter_attachments()}
        first = min(m.log_time for _, _, m in reader.iter_messages(log_time_order=False))
    session, vehicle = metadata["session"], metadata["vehicle"]
    assert session["name"] == "park" and session["seed"] == "0"
    assert session["file"].endswith("park.toml") and session["scamp_station"]
    assert before <= int(session["start_unix_ns"]) <= first <= time.time_ns()
    assert vehicle["firmware_id"] == "SCAMPSIM" and vehicle["lockstep"] == "True"
    assert vehicle["rot_units_per_rad_s"] == "163" and vehicle["tick_hz"] == "50"
    kept = attachments["session.toml"]
    assert kept.media_type == "application/toml"
    assert kept.data == (folder / "session.toml").read_bytes()


def _hex(b64: str) -> str:
    import base64

    return base64.b64decode(b64).hex()


def _child(data: bytes) -> str:
    """The child frame id of an encoded FrameTransform (protobuf field 3, a string)."""
    for name in ("vehicle_true", "vehicle", "target"):
        if b"\x1a" + bytes([len(name)]) + name.encode() in data:
            return name
    raise AssertionError(f"no child frame in {data!r}")


def test_a_killed_station_leaves_session_mcap_readable_up_to_its_last_chunk(tmp_path) -> None:
    """kill -9 mid-session: the file has no summary and its last chunk is unfinished (its
    length still the writer's placeholder), but each chunk written before it is read."""
    station = station_process(
        "run", "park-yaw-failure", "--time-scale", "4", "--out", str(tmp_path)
    )
    assert station.stdout is not None
    for line in station.stdout:
        if "injecting" in line:  # well into the session
            break
    time.sleep(1.0)
    os.kill(station.pid, signal.SIGKILL)
    station.wait(timeout=10)
    (folder,) = tmp_path.glob("park-yaw-failure-*")
    messages, topics = 0, set()
    channels: dict[int, str] = {}
    with (
        open(folder / "session.mcap", "rb") as f,
        pytest.raises((EndOfFile, RecordLengthLimitExceeded)),
    ):
        for record in StreamReader(f).records:
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message):
                messages += 1
                topics.add(channels[record.channel_id])
    assert messages > 1000
    assert {"/wire", "/pose/measured", "/commands", "/scene"} <= topics


def live_url(station) -> str:
    """The address a station said it serves the live view on."""
    for line in station.stdout:
        if "Foxglove live view: connect to " in line:
            url = line.rsplit(" ", 1)[1].strip()
            assert url.startswith("ws://127.0.0.1:")
            return url
    raise AssertionError("the station never said where its live view is")


def receive_poses(url: str, n: int) -> list[int]:
    """Log times of the first `n` /pose/measured messages a Foxglove WebSocket client
    receives, subscribed to that channel as the app subscribes."""
    poses: list[int] = []
    with websockets.sync.client.connect(url, subprotocols=["foxglove.sdk.v1"]) as ws:
        subscribed = False
        while len(poses) < n:
            data = ws.recv(timeout=30)
            if isinstance(data, str):
                op = json.loads(data)
                if op["op"] == "advertise" and not subscribed:
                    ids = [c["id"] for c in op["channels"] if c["topic"] == "/pose/measured"]
                    if ids:
                        subscription = [{"id": 1, "channelId": ids[0]}]
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subscription}))
                        subscribed = True
                continue
            opcode, sub_id, log_time = struct.unpack_from("<BIQ", data)
            if opcode == 1 and sub_id == 1:  # Message Data, on our subscription
                poses.append(log_time)
    return poses


def test_the_live_view_serves_poses_to_a_websocket_client_during_a_session(tmp_path) -> None:
    station = station_process("run", "park-yaw-failure", "--foxglove", "0", "--out", str(tmp_path))
    poses = receive_poses(live_url(station), 10)
    assert station.stdout is not None
    station.stdout.read()
    assert station.wait(timeout=60) == 0
    assert poses == sorted(poses) and poses[-1] > poses[0]  # vehicle time, moving on


def test_watch_serves_the_vehicle_live_too() -> None:
    """The address is said once the channels are made: a client that subscribes to
    /pose/measured at once is served (said earlier, 1 run in 12 was answered "Unknown
    channel ID": the server advertises a channel before it takes subscriptions to it)."""
    station = station_process(
        "watch", "--seconds", "4", "--pose-ms", "100", "--time-scale", "2", "--foxglove", "0"
    )
    poses = receive_poses(live_url(station), 5)
    assert station.stdout is not None
    station.stdout.read()
    assert station.wait(timeout=60) == 0
    assert poses == sorted(poses) and poses[-1] > poses[0]


def test_a_foxglove_port_already_taken_is_one_line_before_anything_starts(tmp_path) -> None:
    taken = LiveView.start(0, "a server already there")
    try:
        station = station_process(
            "run", "park", "--foxglove", str(taken.port), "--out", str(tmp_path)
        )
        out, _ = station.communicate(timeout=60)
    finally:
        taken.stop()
    assert station.returncode == 2, out
    (line,) = out.strip().splitlines()
    assert line.startswith("scamp-station run: cannot serve the Foxglove live view on ")
    assert "Address already in use" in line
    assert not list(tmp_path.iterdir())  # no session folder: nothing started


def test_a_rotation_matrix_becomes_the_same_quaternion_scipy_gives() -> None:
    import numpy as np
    from scipy.spatial.transform import Rotation

    from station.session.records.foxglove_record import _matrix_quaternion

    rotations = list(Rotation.random(500, random_state=1)) + [
        Rotation.from_rotvec(np.pi * axis) for axis in np.eye(3)
    ]
    for rotation in rotations:
        q = np.array(_matrix_quaternion(rotation.as_matrix()))
        x, y, z, w = rotation.as_quat()
        expected = np.array([w, x, y, z]) * (1 if w >= 0 else -1)
        assert np.allclose(q, expected, atol=1e-9) or np.allclose(q, -expected, atol=1e-9)


def test_the_layout_in_docs_is_the_one_the_station_builds_and_names_its_channels() -> None:
    from station.session.records.foxglove_layout import layout_json
    from tests.session_helpers import ROOT

    text = (ROOT / "docs" / "foxglove-layout.json").read_text()
    assert text == layout_json(), "run: python -m station.session.records.foxglove_layout"
    named = set(re.findall(r'"(/[a-z/]+)', text))
    assert named and named <= set(TOPICS)


def test_the_live_view_listens_on_loopback_unless_told_and_warns_when_told() -> None:
    """By default ws://127.0.0.1; --foxglove-host elsewhere is served, with one warning line
    that anyone who reaches it sees the session."""
    import contextlib
    import io

    from station.session.records.live_view import LiveView

    quiet = io.StringIO()
    with contextlib.redirect_stderr(quiet):
        view = LiveView.start(0, "test")
    view.stop()
    assert view.url.startswith("ws://127.0.0.1:") and quiet.getvalue() == ""
    loud = io.StringIO()
    with contextlib.redirect_stderr(loud):
        view = LiveView.start(0, "test", "0.0.0.0")
    view.stop()
    assert view.url.startswith("ws://0.0.0.0:")
    assert "not loopback" in loud.getvalue() and len(loud.getvalue().splitlines()) == 1
