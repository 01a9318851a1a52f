"""The session as Foxglove shows it: typed channels in one foxglove Context, written to
session.mcap as the session runs and, with a live server on the same Context, served to
a Foxglove app while it runs. Log time is the session's wall-clock start plus its vehicle
time, in nanoseconds (Foxglove shows the day it was flown, not 1970); each JSON message also
carries its vehicle time (`vehicle_t`), and the file's metadata `session` says where vehicle
time 0 falls (`start_unix_ns`).

Most channels follow from the wire (each frame sent or received, with its bytes): MOTOR_CMD
gives the commands and the props' arrows, POSE the measured transform and the path, STATUS
the prop speeds and health. The runner adds what only it knows: the targets, its events,
the stream's timing. Where the emulator writes its truth log, the true pose is read from it
as it grows and is a second transform, `vehicle_true`.
"""

from __future__ import annotations

import base64
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import (
    FrameTransformChannel,
    LogChannel,
    PoseInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    FrameTransform,
    LinePrimitive,
    Log,
    LogLevel,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

import protocol as p
from protocol.vehicle import N_PAIRS, N_PROPS, ROTATION_AXIS, TRANSLATION_AXIS
from scamp_cli.json_documents import JsonObject

from ...planning import se3
from ...planning.poses import pose_matrix

WORLD = "world"
VEHICLE = "vehicle"  # the measured pose (POSE)
VEHICLE_TRUE = "vehicle_true"  # the emulator's truth
TARGET = "target"

#: every channel a session writes, topic -> what it carries (docs/foxglove.md lists them)
TOPICS = {
    "/tf": "FrameTransform: world -> vehicle (measured), vehicle_true (truth), target",
    "/pose/measured": "PoseInFrame: the vehicle as POSE measures it",
    "/pose/true": "PoseInFrame: the vehicle as the emulator's truth log has it",
    "/pose/target": "PoseInFrame: the maneuver's target",
    "/scene": "SceneUpdate: the body and its props, the path so far, the target points",
    "/commands": "JSON: the six 8-bit commands of each MOTOR_CMD sent",
    "/status": "JSON: STATUS prop speeds, health, mode and the vehicle's error counters",
    "/gamma": "JSON: gamma of the measured pose and of the target (world frame)",
    "/link": "JSON: the station's link counters, at each STATUS",
    "/stream": "JSON: the command stream's lateness since the last STATUS (ms)",
    "/log": "Log: the session's events (Level 1, Level 2, watchdog trips, faults)",
    "/wire": "JSON: every frame on the wire, its direction, SEQ, TYPE and bytes (base64)",
}

#: uncompressed bytes a chunk holds before it is written: a crash loses at most this much
CHUNK_BYTES = 32 * 1024
PATH_EVERY_S = 0.25  # vehicle seconds between redrawn paths
TRUTH_EVERY_S = 0.05  # vehicle seconds between true poses taken from the truth log
TRUTH_READ_EVERY_S = 0.5  # vehicle seconds between reads of the truth log as it grows

BODY_M = 0.3  # the body drawn as a cube this wide
ARM_M = 0.2  # each prop this far from the centre
ARROW_M = 0.25  # an arrow's length at full command
HEALTHY = Color(r=0.1, g=0.75, b=0.2, a=1.0)
FAILED = Color(r=0.9, g=0.1, b=0.1, a=1.0)
BODY = Color(r=0.6, g=0.65, b=0.7, a=0.5)
PATH = Color(r=0.2, g=0.4, b=0.9, a=1.0)
LEG_POINT = Color(r=0.95, g=0.6, b=0.1, a=0.9)
FINAL_POINT = Color(r=0.1, g=0.75, b=0.2, a=0.9)

_LEVELS = {"info": LogLevel.Info, "warning": LogLevel.Warning, "error": LogLevel.Error}


def _schema(name: str, properties: JsonObject) -> foxglove.Schema:
    """A JSON schema named scamp.NAME (Foxglove shows schema names)."""
    vehicle_t = {"type": "number", "description": "vehicle time (s)"}
    schema = {
        "type": "object",
        "title": f"scamp.{name}",
        "properties": {"vehicle_t": vehicle_t, **properties},
    }
    return foxglove.Schema(
        name=f"scamp.{name}", encoding="jsonschema", data=json.dumps(schema).encode()
    )


_NUMBERS: JsonObject = {"type": "array", "items": {"type": "number"}}
_WIRE_SCHEMA = _schema(
    "Frame",
    {
        "dir": {"type": "string", "description": "tx: station to vehicle; rx: received"},
        "seq": {"type": "integer"},
        "type": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
    },
)


def nanoseconds(vehicle_t: float, start_ns: int = 0) -> int:
    """Vehicle seconds as an MCAP log time: `start_ns` (the wall clock at vehicle time 0, ns
    since the epoch) plus the vehicle time, never before the start."""
    return start_ns + max(0, round(vehicle_t * 1e9))


_TICK_START = b'{"t": '


def _truth_time(line: bytes) -> float | None:
    """A truth log line's vehicle time, read off its start (a tick's line begins with it:
    json.dumps keeps the record's order), without decoding the rest: one in every two or
    three lines is drawn. None for the header, or a line that is not a tick's."""
    if not line.startswith(_TICK_START):
        return None
    end = line.find(b",", len(_TICK_START))
    try:
        return float(line[len(_TICK_START) : end])
    except ValueError:
        return None


def _timestamp(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _quaternion(wxyz: Sequence[float]) -> Quaternion:
    w, x, y, z = wxyz
    return Quaternion(x=x, y=y, z=z, w=w)


def _matrix_quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a rotation matrix (Shepperd: from its largest component, so that no
    division is by a small number)."""
    trace = float(r[0, 0] + r[1, 1] + r[2, 2])
    k = int(np.argmax([trace, r[0, 0], r[1, 1], r[2, 2]]))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = ((r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4)
    w, x, y, z = (float(v) for v in q)
    return (w, x, y, z) if w >= 0 else (-w, -x, -y, -z)


def _pointing(direction: np.ndarray) -> Quaternion:
    """The rotation that turns an arrow's +x onto the unit vector `direction`."""
    x = np.array([1.0, 0.0, 0.0])
    dot = float(x @ direction)
    if dot < -0.999999:
        return Quaternion(x=0.0, y=0.0, z=1.0, w=0.0)  # half a turn about z
    axis = np.cross(x, direction)
    q = np.array([1.0 + dot, *axis])
    q /= np.linalg.norm(q)
    return Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))


def prop_layout() -> list[tuple[np.ndarray, np.ndarray]]:
    """Where each prop sits in the body frame and the way it pushes at a positive command,
    as the spec's pairing implies: pair k pushes along TRANSLATION_AXIS[k] and turns about
    ROTATION_AXIS[k], so its "a" prop sits on the axis that makes a positive push turn the
    body positively about that axis, and its "b" prop opposite."""
    layout = []
    for k in range(N_PAIRS):
        push = np.eye(3)[TRANSLATION_AXIS[k]]
        arm = np.cross(push, np.eye(3)[ROTATION_AXIS[k]]) * ARM_M
        layout += [(arm, push), (-arm, push)]
    return layout


# each prop's place, and its arrow's orientation for a positive and a negative command
_PROPS = [
    (Vector3(x=float(at[0]), y=float(at[1]), z=float(at[2])), _pointing(push), _pointing(-push))
    for at, push in prop_layout()
]


class JsonChannel:
    """One JSON channel of a FoxgloveRecord: `log(vehicle_t, record)`."""

    def __init__(self, channel: foxglove.Channel, start_ns: int) -> None:
        self._channel = channel
        self._start_ns = start_ns

    def log(self, vehicle_t: float, record: JsonObject) -> None:
        self._channel.log(record, log_time=nanoseconds(vehicle_t, self._start_ns))


class FoxgloveRecord:
    """The session's channels, written to `path` (session.mcap; None: no file) and to a
    live server on the same `context` if there is one. `truth_log`: the emulator's truth
    log, read as it grows."""

    def __init__(
        self,
        path: Path | None,
        context: foxglove.Context | None = None,
        truth_log: Path | None = None,
        start_ns: int | None = None,
    ) -> None:
        """`start_ns`: the wall clock at vehicle time 0, ns since the epoch (default now)."""
        self.start_ns = time.time_ns() if start_ns is None else start_ns
        # held for the record's life: a Context no one holds is collected, and closes its
        # channels with it
        self._context = ctx = context or foxglove.Context()
        self._writer = (
            foxglove.open_mcap(
                path,
                context=ctx,
                writer_options=foxglove.mcap.MCAPWriteOptions(chunk_size=CHUNK_BYTES),
            )
            if path is not None
            else None
        )
        self._closed = False
        self._tf = FrameTransformChannel("/tf", context=ctx)
        self._measured = PoseInFrameChannel("/pose/measured", context=ctx)
        self._true = PoseInFrameChannel("/pose/true", context=ctx)
        self._target_pose = PoseInFrameChannel("/pose/target", context=ctx)
        self._scene = SceneUpdateChannel("/scene", context=ctx)
        self._log = LogChannel("/log", context=ctx)

        def json_channel(topic: str, name: str, properties: JsonObject) -> foxglove.Channel:
            return foxglove.Channel(
                topic, schema=_schema(name, properties), message_encoding="json", context=ctx
            )

        self._commands = json_channel("/commands", "Commands", {"cmd": _NUMBERS})
        self._status = json_channel(
            "/status",
            "Status",
            {"speeds": _NUMBERS, "healthy": {"type": "array"}, "mode": {"type": "string"}},
        )
        self._gamma = json_channel(
            "/gamma", "Gamma", {"measured": _NUMBERS, "target": _NUMBERS, "error": _NUMBERS}
        )
        self._link = json_channel("/link", "LinkCounters", {})
        self._stream = json_channel("/stream", "StreamTiming", {})
        self._wire = foxglove.Channel(
            "/wire", schema=_WIRE_SCHEMA, message_encoding="json", context=ctx
        )
        self._truth_path = truth_log
        self._truth_at = 0  # bytes of the truth log read so far
        self._truth_rest = b""
        self._truth_t = -math.inf
        self._truth_read_at = -math.inf
        self._commanded: tuple[int, ...] = (0,) * N_PROPS
        self._healthy = p.ALL_PROPS_OK
        self._path: list[Point3] = []
        self._path_drawn = -math.inf
        # the maneuver's target: its position and attitude, and its gamma (set once a target)
        self._target: tuple[list[float], tuple[float, float, float, float]] | None = None
        self._target_gamma: list[float] = []
        self._points: list[tuple[np.ndarray, bool]] = []  # (position, final?)

    def _ns(self, vehicle_t: float) -> int:
        return nanoseconds(vehicle_t, self.start_ns)

    def _stamp(self, vehicle_t: float) -> Timestamp:
        return _timestamp(self._ns(vehicle_t))

    def json_channel(self, topic: str, name: str, properties: JsonObject) -> JsonChannel:
        """A channel of JSON records of the caller's own (the pilot's demands), on the same
        file and live view, each stamped with its vehicle time."""
        channel = foxglove.Channel(
            topic, schema=_schema(name, properties), message_encoding="json", context=self._context
        )
        return JsonChannel(channel, self.start_ns)

    def describe(self, name: str, fields: dict[str, object]) -> None:
        """MCAP metadata `name`: each field as text (nothing without a file)."""
        if self._writer is not None:
            self._writer.write_metadata(name, {k: str(v) for k, v in fields.items()})

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """A file kept in session.mcap beside the messages (the session file, say)."""
        if self._writer is not None:
            now = time.time_ns()
            self._writer.attach(
                log_time=now, create_time=now, name=name, media_type=media_type, data=data
            )

    # ------------------------------------------------------------------- from the wire
    def wire(
        self,
        direction: str,
        seq: int,
        message: p.Message | p.Undecodable,
        vehicle_t: float,
        raw: bytes,
    ) -> None:
        """One frame on the wire (a VehicleLink wire listener)."""
        ns = self._ns(vehicle_t)
        name = (
            message.TYPE.name
            if isinstance(message, p.Message)
            else f"0x{message.frame.type:02X} (undecodable)"
        )
        # written out by hand, not json.dumps of a dict: the recording runs on the stream's
        # loop, twice for every frame (the names and base64 need no escaping)
        data = base64.b64encode(raw).decode()
        t = f"{vehicle_t:.6f}"
        self._wire.log(
            f'{{"vehicle_t": {t}, "dir": "{direction}", "seq": {seq}, "type": "{name}", '
            f'"data": "{data}"}}',
            log_time=ns,
        )
        if isinstance(message, p.MotorCmd):
            self._commanded = message.commands
            self._commands.log(
                f'{{"vehicle_t": {t}, "cmd": [{", ".join(map(str, message.commands))}]}}',
                log_time=ns,
            )
        elif isinstance(message, p.Pose):
            self._pose(message)
        elif isinstance(message, p.Status):
            self._healthy = message.prop_ok
            self._status.log(
                {
                    "vehicle_t": vehicle_t,
                    "speeds": list(message.prop_speeds),
                    "healthy": [bool(message.prop_ok >> i & 1) for i in range(N_PROPS)],
                    "mode": message.mode.name,
                    "watchdog_tripped": message.watchdog_tripped,
                    "rx_crc_errors": message.rx_crc_errors,
                    "rx_bad_frames": message.rx_bad_frames,
                },
                log_time=ns,
            )

    def _pose(self, msg: p.Pose) -> None:
        t = msg.time_ms / 1000.0  # the vehicle's own stamp
        ns = self._ns(t)
        stamp = self._stamp(t)
        position, attitude = msg.position_m, msg.attitude
        self._pose_out(VEHICLE, self._measured, position, attitude, stamp, ns)
        measured = [float(v) for v in se3.gamma(pose_matrix(msg))]
        gamma: dict[str, object] = {"vehicle_t": t, "measured": measured}
        if self._target is not None:
            target = self._target_gamma
            gamma["target"] = target
            gamma["error"] = [a - b for a, b in zip(measured, target, strict=True)]
            self._target_out(stamp, ns)
        self._gamma.log(gamma, log_time=ns)
        self._path.append(Point3(x=position[0], y=position[1], z=position[2]))
        self._scene_out(stamp, ns, draw_path=t - self._path_drawn >= PATH_EVERY_S)
        if t - self._truth_read_at >= TRUTH_READ_EVERY_S:
            self._truth_read_at = t
            self._read_truth()

    # -------------------------------------------------------------- from the runner
    def target(self, vehicle_t: float, target: np.ndarray) -> None:
        """The maneuver's target (a world pose) from now on."""
        self._target = ([float(v) for v in target[:3, 3]], _matrix_quaternion(target[:3, :3]))
        self._target_gamma = [float(v) for v in se3.gamma(target)]
        self._points.append((target[:3, 3].copy(), True))
        self._target_out(self._stamp(vehicle_t), self._ns(vehicle_t))

    def target_point(self, vehicle_t: float, point: np.ndarray) -> None:
        """An intermediate target point (Level 1's next leg goal, a world pose)."""
        self._points.append((point[:3, 3].copy(), False))

    def event(self, vehicle_t: float, text: str, level: str = "info") -> None:
        ns = self._ns(vehicle_t)
        self._log.log(
            Log(
                timestamp=self._stamp(vehicle_t), level=_LEVELS[level], message=text, name="station"
            ),
            log_time=ns,
        )

    def link(
        self, vehicle_t: float, counters: dict[str, object], lateness_s: Sequence[float]
    ) -> None:
        """The link's counters and the stream's lateness since the last call."""
        ns = self._ns(vehicle_t)
        self._link.log({"vehicle_t": vehicle_t, **counters}, log_time=ns)
        if lateness_s:  # plain Python: numpy's percentile costs more than the whole record
            late_ms = [1000.0 * v for v in lateness_s]
            stream = {
                "vehicle_t": vehicle_t,
                "late_ms_mean": sum(late_ms) / len(late_ms),
                "late_ms_max": max(late_ms),
                "commands": len(late_ms),
            }
            self._stream.log(stream, log_time=ns)

    # -------------------------------------------------------------------- the truth
    def _read_truth(self, to_the_end: bool = False) -> None:
        """True poses from the truth log's new lines (one in TRUTH_EVERY_S of them)."""
        path = self._truth_path
        if path is None:
            return
        try:
            with open(path, "rb") as f:
                f.seek(0, 2)
                if f.tell() < self._truth_at:  # the vehicle began it again (lockstep)
                    self._truth_at, self._truth_rest, self._truth_t = 0, b"", -math.inf
                f.seek(self._truth_at)
                data = f.read()
        except OSError:
            return
        self._truth_at += len(data)
        lines = (self._truth_rest + data).split(b"\n")
        self._truth_rest = lines.pop()  # a line not yet whole
        skipped: bytes | None = None
        for line in lines:
            t = _truth_time(line)
            if t is None:
                continue  # the header, or a line that is not a tick's
            if t - self._truth_t < TRUTH_EVERY_S:
                skipped = line
                continue
            skipped = None
            self._truth_line_out(line)
        if to_the_end and skipped is not None:  # where the vehicle ended
            self._truth_line_out(skipped)

    def _truth_line_out(self, line: bytes) -> None:
        try:
            record = json.loads(line)
        except ValueError:
            return
        if isinstance(record, dict):
            self._truth_out(record)

    def _truth_out(self, record: dict[str, Any]) -> None:
        t = float(record["t"])
        self._truth_t = t
        stamp, ns = self._stamp(t), self._ns(t)
        self._pose_out(VEHICLE_TRUE, self._true, record["p"], record["q"], stamp, ns)

    # ------------------------------------------------------------------- writing
    def _pose_out(
        self,
        child: str,
        channel: PoseInFrameChannel,
        position: Sequence[float],
        attitude: Sequence[float],
        stamp: Timestamp,
        ns: int,
    ) -> None:
        """A pose in the world frame, both ways Foxglove takes one: as the transform from
        `world` to the frame `child`, and on its own PoseInFrame channel."""
        x, y, z = position
        translation, rotation = Vector3(x=x, y=y, z=z), _quaternion(attitude)
        self._tf.log(
            FrameTransform(
                timestamp=stamp,
                parent_frame_id=WORLD,
                child_frame_id=child,
                translation=translation,
                rotation=rotation,
            ),
            log_time=ns,
        )
        pose = Pose(position=translation, orientation=rotation)
        channel.log(PoseInFrame(timestamp=stamp, frame_id=WORLD, pose=pose), log_time=ns)

    def _target_out(self, stamp: Timestamp, ns: int) -> None:
        assert self._target is not None
        position, attitude = self._target
        self._pose_out(TARGET, self._target_pose, position, attitude, stamp, ns)

    def _scene_out(self, stamp: Timestamp, ns: int, draw_path: bool) -> None:
        arrows = []
        for i, (at, forward, reverse) in enumerate(_PROPS):
            command = self._commanded[i]
            length = 0.02 + ARROW_M * abs(command) / 127.0
            arrows.append(
                ArrowPrimitive(
                    pose=Pose(position=at, orientation=forward if command >= 0 else reverse),
                    shaft_length=0.7 * length,
                    shaft_diameter=0.02,
                    head_length=0.3 * length,
                    head_diameter=0.045,
                    color=HEALTHY if self._healthy >> i & 1 else FAILED,
                )
            )
        body = SceneEntity(
            timestamp=stamp,
            frame_id=VEHICLE,
            id="vehicle",
            frame_locked=True,
            cubes=[
                CubePrimitive(
                    size=Vector3(x=BODY_M, y=BODY_M, z=BODY_M),
                    color=BODY,
                )
            ],
            arrows=arrows,
        )
        entities = [body, self._points_entity(stamp)]
        if draw_path and len(self._path) > 1:
            self._path_drawn = stamp.sec + stamp.nsec * 1e-9
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD,
                    id="path",
                    lines=[LinePrimitive(thickness=0.01, points=list(self._path), color=PATH)],
                )
            )
        self._scene.log(SceneUpdate(entities=entities), log_time=ns)

    def _points_entity(self, stamp: Timestamp) -> SceneEntity:
        spheres = [
            SpherePrimitive(
                pose=Pose(position=Vector3(x=float(x), y=float(y), z=float(z))),
                size=Vector3(x=d, y=d, z=d),
                color=FINAL_POINT if final else LEG_POINT,
            )
            for (x, y, z), final in self._points
            for d in [0.06 if final else 0.035]
        ]
        return SceneEntity(timestamp=stamp, frame_id=WORLD, id="target-points", spheres=spheres)

    def close(self) -> None:
        """The rest of the truth log, then the file's summary and index."""
        if self._closed:
            return
        self._closed = True
        self._read_truth(to_the_end=True)
        if self._writer is not None:
            self._writer.close()
