"""Typed messages: one frozen, slotted dataclass per TYPE in docs/protocol.md.

Each validates its fields on construction (FieldValueError names the field),
`pack()` gives its payload, `unpack(payload)` builds it from one (PayloadLengthError
when the length is wrong). `decode(frame)` returns the message a frame carries.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, TypeVar

from .errors import FieldValueError, PayloadLengthError, ProtocolError, UnknownTypeError
from .framing import HEADER_SIZE, Frame, FrameReader, encode
from .vehicle import N_PROPS

PROTOCOL_VERSION = 1


class MsgType(enum.IntEnum):
    HELLO = 0x01
    ARM = 0x02
    HELLO_SIGNED = 0x03  # signed sessions (docs/protocol.md): never signed itself
    MOTOR_CMD = 0x10
    HEARTBEAT = 0x11
    SET_RATE = 0x12
    ACK = 0x80
    HELLO_ACK = 0x81
    STATUS = 0x82
    POSE = 0x83
    HELLO_ACK_SIGNED = 0x84  # signed sessions: the vehicle's first signed frame
    SIM_FAULT = 0xF0
    SIM_RESET = 0xF1
    SIM_CURRENT = 0xF2
    # out of band (docs/protocol.md, "Lockstep"): no line time, no SEQ number
    SIM_LOCKSTEP = 0xF3
    SIM_STEP = 0xF4
    SIM_CLOCK = 0xF8


class Result(enum.IntEnum):
    """ACK result codes."""

    OK = 0
    BAD_LENGTH = 1
    BAD_VALUE = 2
    UNKNOWN_TYPE = 3
    DENIED = 4
    NOT_ARMED = 5


class Mode(enum.IntEnum):
    DISARMED = 0
    ARMED = 1
    FAILSAFE = 2


class FaultKind(enum.IntEnum):
    RECOVER = 0
    DEAD = 1
    STUCK = 2
    WEAK = 3


HELLO_ACK_FLAG_SIMULATOR = 0x01
HELLO_ACK_FLAG_LOCKSTEP = 0x02  # our extension: the vehicle takes SIM_LOCKSTEP and SIM_STEP
STATUS_FLAG_WATCHDOG_TRIPPED = 0x01
ALL_PROPS_OK = (1 << N_PROPS) - 1
QUATERNION_SCALE = 1 << 14


def _check_int(msg: str, name: str, value: int, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise FieldValueError(msg, name, value, f"an integer {lo}..{hi}")
    if not lo <= value <= hi:
        raise FieldValueError(msg, name, value, f"{lo}..{hi}")


def _check_ints(msg: str, name: str, values: tuple[int, ...], n: int, lo: int, hi: int) -> None:
    if not isinstance(values, tuple) or len(values) != n:
        raise FieldValueError(msg, name, values, f"a tuple of {n} integers {lo}..{hi}")
    for i, v in enumerate(values):
        _check_int(msg, f"{name}[{i}]", v, lo, hi)


_U8 = (0, 0xFF)
_U16 = (0, 0xFFFF)
_U32 = (0, 0xFFFFFFFF)
_U64 = (0, 2**64 - 1)
_I8 = (-128, 127)
_I16 = (-32768, 32767)
_I32 = (-(2**31), 2**31 - 1)

M = TypeVar("M", bound="Message")
T = TypeVar("T")


def _make_builder(cls: type[Message]) -> Callable[..., Message]:
    """A function that sets each slot in turn: a frozen dataclass __init__ without the checks.

    `_from_fields` uses it for fields whose ranges the struct format already guarantees
    (after checking what the format cannot, such as enum codes): the streamed messages are
    the decoder's hot path. Generated the way dataclasses generates __init__, so no loop.
    """
    names = [f.name for f in dataclasses.fields(cls)]
    env: dict[str, object] = {"new": object.__new__, "cls": cls}
    env.update({f"set_{n}": cls.__dict__[n].__set__ for n in names})
    lines = [f"def build({', '.join(names)}):", "    obj = new(cls)"]
    lines += [f"    set_{n}(obj, {n})" for n in names]
    lines.append("    return obj")
    exec("\n".join(lines), env)
    return env["build"]  # type: ignore[return-value]


@dataclass(frozen=True, slots=True)
class Message:
    """Base of all messages; subclasses set TYPE and STRUCT."""

    TYPE: ClassVar[MsgType]
    STRUCT: ClassVar[struct.Struct]

    def pack(self) -> bytes:
        return self.STRUCT.pack(*self._fields())

    def _fields(self) -> tuple[int | bytes, ...]:
        raise NotImplementedError

    @classmethod
    def unpack(cls: type[M], payload: bytes) -> M:
        if len(payload) != cls.STRUCT.size:
            raise PayloadLengthError(cls.TYPE.name, cls.STRUCT.size, len(payload))
        return cls._from_fields(cls.STRUCT.unpack(payload))

    @classmethod
    def _from_fields(cls: type[M], fields: tuple[int | bytes, ...]) -> M:
        return cls(*fields)

    def to_frame(self, seq: int) -> bytes:
        """The whole frame's bytes, with this SEQ."""
        return encode(seq, int(self.TYPE), self.pack())


@dataclass(frozen=True, slots=True)
class Hello(Message):
    TYPE = MsgType.HELLO
    STRUCT = struct.Struct(">B")
    protocol_version: int = PROTOCOL_VERSION

    def __post_init__(self) -> None:
        _check_int("HELLO", "protocol_version", self.protocol_version, *_U8)

    def _fields(self) -> tuple[int, ...]:
        return (self.protocol_version,)


@dataclass(frozen=True, slots=True)
class Arm(Message):
    """ARM 1 arms, ARM 0 disarms; any other value is BAD_VALUE."""

    TYPE = MsgType.ARM
    STRUCT = struct.Struct(">B")
    arm: bool = True

    def __post_init__(self) -> None:
        if self.arm not in (0, 1):
            raise FieldValueError("ARM", "arm", self.arm, "0 (disarm) or 1 (arm)")
        object.__setattr__(self, "arm", bool(self.arm))

    def _fields(self) -> tuple[int, ...]:
        return (int(self.arm),)


@dataclass(frozen=True, slots=True)
class MotorCmd(Message):
    """Six i8 prop commands, props 1..6."""

    TYPE = MsgType.MOTOR_CMD
    STRUCT = struct.Struct(">6b")
    commands: tuple[int, ...] = (0, 0, 0, 0, 0, 0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "commands", tuple(self.commands))
        _check_ints("MOTOR_CMD", "commands", self.commands, N_PROPS, *_I8)

    def _fields(self) -> tuple[int, ...]:
        return self.commands

    @classmethod
    def _from_fields(cls, fields: tuple[int | bytes, ...]) -> MotorCmd:
        return cls._BUILD(  # type: ignore[attr-defined, no-any-return]
            fields
        )


@dataclass(frozen=True, slots=True)
class Heartbeat(Message):
    TYPE = MsgType.HEARTBEAT
    STRUCT = struct.Struct(">")

    def _fields(self) -> tuple[int, ...]:
        return ()


STREAM_TYPES = (MsgType.STATUS, MsgType.POSE)


@dataclass(frozen=True, slots=True)
class SetRate(Message):
    """Period of the STATUS or POSE stream in ms (0 turns it off)."""

    TYPE = MsgType.SET_RATE
    STRUCT = struct.Struct(">BH")
    stream: int = MsgType.STATUS
    period_ms: int = 100

    def __post_init__(self) -> None:
        if self.stream not in STREAM_TYPES:
            raise FieldValueError("SET_RATE", "type", self.stream, "0x82 (STATUS) or 0x83 (POSE)")
        object.__setattr__(self, "stream", MsgType(self.stream))
        _check_int("SET_RATE", "period_ms", self.period_ms, *_U16)

    def _fields(self) -> tuple[int, ...]:
        return (int(self.stream), self.period_ms)


@dataclass(frozen=True, slots=True)
class Ack(Message):
    """The answer to the frame with SEQ `seq` and TYPE `type`."""

    TYPE = MsgType.ACK
    STRUCT = struct.Struct(">BBB")
    seq: int = 0
    type: int = 0
    result: Result = Result.OK

    def __post_init__(self) -> None:
        _check_int("ACK", "seq", self.seq, *_U8)
        _check_int("ACK", "type", self.type, *_U8)
        try:
            object.__setattr__(self, "result", Result(self.result))
        except ValueError:
            raise FieldValueError("ACK", "result", self.result, "0..5") from None

    def _fields(self) -> tuple[int, ...]:
        return (self.seq, self.type, int(self.result))

    @classmethod
    def _from_fields(cls, fields: tuple[int | bytes, ...]) -> Ack:
        seq, type_, result = fields
        if not isinstance(result, int) or result >= len(_RESULTS):
            raise FieldValueError("ACK", "result", result, "0..5")
        return cls._BUILD(  # type: ignore[attr-defined, no-any-return]
            seq, type_, _RESULTS[result]
        )


@dataclass(frozen=True, slots=True)
class HelloAck(Message):
    TYPE = MsgType.HELLO_ACK
    STRUCT = struct.Struct(">BBHHHHBB8s")
    protocol_version: int = PROTOCOL_VERSION
    n_props: int = N_PROPS
    tick_hz: int = 50
    rot_units_per_rad_s: int = 163
    trans_units_per_m_s: int = 500
    watchdog_ms: int = 500
    time_scale: int = 1
    flags: int = 0
    firmware_id: str = ""

    def __post_init__(self) -> None:
        for name in ("protocol_version", "n_props", "time_scale", "flags"):
            _check_int("HELLO_ACK", name, getattr(self, name), *_U8)
        for name in ("tick_hz", "rot_units_per_rad_s", "trans_units_per_m_s", "watchdog_ms"):
            _check_int("HELLO_ACK", name, getattr(self, name), *_U16)
        fid = self.firmware_id
        if not isinstance(fid, str) or len(fid) > 8 or not fid.isascii() or "\0" in fid:
            raise FieldValueError("HELLO_ACK", "firmware_id", fid, "up to 8 ASCII characters")

    @property
    def simulator(self) -> bool:
        return bool(self.flags & HELLO_ACK_FLAG_SIMULATOR)

    @property
    def lockstep(self) -> bool:
        """The vehicle offers lockstep (a simulator that takes SIM_LOCKSTEP and SIM_STEP)."""
        return self.simulator and bool(self.flags & HELLO_ACK_FLAG_LOCKSTEP)

    def _fields(self) -> tuple[int | bytes, ...]:
        return (
            self.protocol_version,
            self.n_props,
            self.tick_hz,
            self.rot_units_per_rad_s,
            self.trans_units_per_m_s,
            self.watchdog_ms,
            self.time_scale,
            self.flags,
            self.firmware_id.encode("ascii"),
        )

    @classmethod
    def _from_fields(cls, fields: tuple[int | bytes, ...]) -> HelloAck:
        *numbers, raw_id = fields
        assert isinstance(raw_id, bytes)
        name = raw_id.rstrip(b"\0")
        if b"\0" in name or not name.isascii():
            raise FieldValueError("HELLO_ACK", "firmware_id", raw_id, "ASCII, zero padded")
        return cls(*numbers, name.decode("ascii"))  # type: ignore[arg-type, call-arg]


NONCE_BYTES = 8  # a signed session's nonces (protocol.signing)


def _check_nonce(msg: str, nonce: bytes) -> None:
    if not isinstance(nonce, bytes) or len(nonce) != NONCE_BYTES:
        raise FieldValueError(msg, "nonce", nonce, f"{NONCE_BYTES} bytes")


@dataclass(frozen=True, slots=True)
class HelloSigned(Message):
    """The station asks for a signed session under key `key_id`, with a fresh nonce."""

    TYPE = MsgType.HELLO_SIGNED
    STRUCT = struct.Struct(">BB8s")
    protocol_version: int = PROTOCOL_VERSION
    key_id: int = 1
    nonce: bytes = bytes(NONCE_BYTES)

    def __post_init__(self) -> None:
        _check_int("HELLO_SIGNED", "protocol_version", self.protocol_version, *_U8)
        _check_int("HELLO_SIGNED", "key_id", self.key_id, *_U8)
        _check_nonce("HELLO_SIGNED", self.nonce)

    def _fields(self) -> tuple[int | bytes, ...]:
        return (self.protocol_version, self.key_id, self.nonce)


@dataclass(frozen=True, slots=True)
class HelloAckSigned(Message):
    """The vehicle's answer to HELLO_SIGNED: HELLO_ACK's fields and a fresh nonce of its own
    (sent signed under the new session key)."""

    TYPE = MsgType.HELLO_ACK_SIGNED
    STRUCT = struct.Struct(">20s8s")
    hello_ack: HelloAck = HelloAck()
    nonce: bytes = bytes(NONCE_BYTES)

    def __post_init__(self) -> None:
        if not isinstance(self.hello_ack, HelloAck):
            raise FieldValueError("HELLO_ACK_SIGNED", "hello_ack", self.hello_ack, "a HelloAck")
        _check_nonce("HELLO_ACK_SIGNED", self.nonce)

    def _fields(self) -> tuple[int | bytes, ...]:
        return (self.hello_ack.pack(), self.nonce)

    @classmethod
    def _from_fields(cls, fields: tuple[int | bytes, ...]) -> HelloAckSigned:
        ack, nonce = fields
        assert isinstance(ack, bytes) and isinstance(nonce, bytes)
        return cls(HelloAck.unpack(ack), nonce)


@dataclass(frozen=True, slots=True)
class Status(Message):
    TYPE = MsgType.STATUS
    STRUCT = struct.Struct(">IBBB6bHHB")
    time_ms: int = 0
    mode: Mode = Mode.DISARMED
    prop_ok: int = ALL_PROPS_OK
    last_cmd_seq: int = 0
    prop_speeds: tuple[int, ...] = (0, 0, 0, 0, 0, 0)
    rx_crc_errors: int = 0
    rx_bad_frames: int = 0
    flags: int = 0

    def __post_init__(self) -> None:
        _check_int("STATUS", "time_ms", self.time_ms, *_U32)
        try:
            object.__setattr__(self, "mode", Mode(self.mode))
        except ValueError:
            raise FieldValueError("STATUS", "mode", self.mode, "0..2") from None
        _check_int("STATUS", "prop_ok", self.prop_ok, *_U8)
        _check_int("STATUS", "last_cmd_seq", self.last_cmd_seq, *_U8)
        object.__setattr__(self, "prop_speeds", tuple(self.prop_speeds))
        _check_ints("STATUS", "prop_speeds", self.prop_speeds, N_PROPS, *_I8)
        _check_int("STATUS", "rx_crc_errors", self.rx_crc_errors, *_U16)
        _check_int("STATUS", "rx_bad_frames", self.rx_bad_frames, *_U16)
        _check_int("STATUS", "flags", self.flags, *_U8)

    def prop_healthy(self, prop: int) -> bool:
        """Health bit of prop 1..6."""
        return bool(self.prop_ok >> (prop - 1) & 1)

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.flags & STATUS_FLAG_WATCHDOG_TRIPPED)

    def _fields(self) -> tuple[int, ...]:
        return (
            self.time_ms,
            int(self.mode),
            self.prop_ok,
            self.last_cmd_seq,
            *self.prop_speeds,
            self.rx_crc_errors,
            self.rx_bad_frames,
            self.flags,
        )

    @classmethod
    def _from_fields(cls, fields: tuple[int | bytes, ...]) -> Status:
        f: tuple[int, ...] = fields  # type: ignore[assignment]
        if f[1] >= len(_MODES):
            raise FieldValueError("STATUS", "mode", f[1], "0..2")
        return cls._BUILD(  # type: ignore[attr-defined, no-any-return]
            f[0], _MODES[f[1]], f[2], f[3], f[4:10], f[10], f[11], f[12]
        )


@dataclass(frozen=True, slots=True)
class Pose(Message):
    """Position in micrometres (world frame) and the body-to-world quaternion scaled by 2^14."""

    TYPE = MsgType.POSE
    STRUCT = struct.Struct(">I3i4h")
    time_ms: int = 0
    position_um: tuple[int, int, int] = (0, 0, 0)
    quaternion: tuple[int, int, int, int] = (QUATERNION_SCALE, 0, 0, 0)

    def __post_init__(self) -> None:
        _check_int("POSE", "time_ms", self.time_ms, *_U32)
        object.__setattr__(self, "position_um", tuple(self.position_um))
        object.__setattr__(self, "quaternion", tuple(self.quaternion))
        _check_ints("POSE", "position_um", self.position_um, 3, *_I32)
        _check_ints("POSE", "quaternion", self.quaternion, 4, *_I16)

    @property
    def position_m(self) -> tuple[float, float, float]:
        x, y, z = self.position_um
        return (x * 1e-6, y * 1e-6, z * 1e-6)

    @property
    def attitude(self) -> tuple[float, float, float, float]:
        """Unit quaternion (w, x, y, z), renormalised after the 2^14 quantisation."""
        w, x, y, z = (c / QUATERNION_SCALE for c in self.quaternion)
        n = (w * w + x * x + y * y + z * z) ** 0.5
        if n == 0.0:
            raise FieldValueError("POSE", "quaternion", self.quaternion, "a non-zero quaternion")
        return (w / n, x / n, y / n, z / n)

    @classmethod
    def from_pose(
        cls,
        time_ms: int,
        position_m: tuple[float, float, float],
        quaternion: tuple[float, float, float, float],
    ) -> Pose:
        """Quantise a pose in metres and a unit quaternion to the wire's units."""
        pos = tuple(_saturate(round(c * 1e6), *_I32) for c in position_m)
        quat = tuple(_saturate(round(c * QUATERNION_SCALE), *_I16) for c in quaternion)
        return cls(time_ms, pos, quat)  # type: ignore[arg-type]

    def _fields(self) -> tuple[int, ...]:
        return (self.time_ms, *self.position_um, *self.quaternion)

    @classmethod
    def _from_fields(cls, fields: tuple[int | bytes, ...]) -> Pose:
        return cls._BUILD(  # type: ignore[attr-defined, no-any-return]
            fields[0], fields[1:4], fields[4:8]
        )


def _saturate(value: int, lo: int, hi: int) -> int:
    return lo if value < lo else hi if value > hi else value


@dataclass(frozen=True, slots=True)
class SimFault(Message):
    """Inject a fault on prop 1..6 (simulator only)."""

    TYPE = MsgType.SIM_FAULT
    STRUCT = struct.Struct(">BBb")
    prop: int = 1
    kind: FaultKind = FaultKind.RECOVER
    value: int = 0

    def __post_init__(self) -> None:
        _check_int("SIM_FAULT", "prop", self.prop, 1, N_PROPS)
        try:
            object.__setattr__(self, "kind", FaultKind(self.kind))
        except ValueError:
            raise FieldValueError("SIM_FAULT", "kind", self.kind, "0..3") from None
        if self.kind is FaultKind.WEAK:
            _check_int("SIM_FAULT", "value", self.value, 0, 100)
        else:
            _check_int("SIM_FAULT", "value", self.value, *_I8)

    def _fields(self) -> tuple[int, ...]:
        return (self.prop, int(self.kind), self.value)


@dataclass(frozen=True, slots=True)
class SimReset(Message):
    TYPE = MsgType.SIM_RESET
    STRUCT = struct.Struct(">")

    def _fields(self) -> tuple[int, ...]:
        return ()


@dataclass(frozen=True, slots=True)
class SimCurrent(Message):
    """Water current in mm/s, world frame (simulator only)."""

    TYPE = MsgType.SIM_CURRENT
    STRUCT = struct.Struct(">3h")
    current_mm_s: tuple[int, int, int] = (0, 0, 0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "current_mm_s", tuple(self.current_mm_s))
        _check_ints("SIM_CURRENT", "current_mm_s", self.current_mm_s, 3, *_I16)

    def _fields(self) -> tuple[int, ...]:
        return self.current_mm_s

    @classmethod
    def _from_fields(cls, fields: tuple[int | bytes, ...]) -> SimCurrent:
        return cls(fields)  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class SimLockstep(Message):
    """Engage lockstep (the vehicle restarts at time 0 and its clock stands still until
    granted time) or leave it (the clock runs in real time again). Out of band; answered by
    SIM_CLOCK."""

    TYPE = MsgType.SIM_LOCKSTEP
    STRUCT = struct.Struct(">B")
    engage: bool = True

    def __post_init__(self) -> None:
        if self.engage not in (0, 1):
            raise FieldValueError("SIM_LOCKSTEP", "engage", self.engage, "0 (leave) or 1 (engage)")
        object.__setattr__(self, "engage", bool(self.engage))

    def _fields(self) -> tuple[int, ...]:
        return (int(self.engage),)


def microseconds(t: float) -> int:
    """Vehicle seconds as lockstep's frames carry them: whole microseconds, rounded up (a
    frame whole at t is whole then; a timer due at t is due by then)."""
    return math.ceil(t * 1e6 - 1e-6)


@dataclass(frozen=True, slots=True)
class SimStep(Message):
    """A grant of vehicle time: run until vehicle time `until_us` (microseconds since the
    vehicle restarted into lockstep), or until a frame it sends is whole at the station,
    whichever comes first. Out of band; answered by SIM_CLOCK."""

    TYPE = MsgType.SIM_STEP
    STRUCT = struct.Struct(">Q")
    until_us: int = 0

    def __post_init__(self) -> None:
        _check_int("SIM_STEP", "until_us", self.until_us, *_U64)

    def _fields(self) -> tuple[int, ...]:
        return (self.until_us,)


@dataclass(frozen=True, slots=True)
class SimClock(Message):
    """Where the vehicle's clock stands (microseconds), after a SIM_LOCKSTEP or SIM_STEP;
    `result` OK, or why the request was not honoured (BAD_VALUE: a grant to a time already
    past; DENIED: a grant while lockstep is not engaged). Out of band, vehicle to station."""

    TYPE = MsgType.SIM_CLOCK
    STRUCT = struct.Struct(">QB")
    time_us: int = 0
    result: Result = Result.OK

    def __post_init__(self) -> None:
        _check_int("SIM_CLOCK", "time_us", self.time_us, *_U64)
        try:
            object.__setattr__(self, "result", Result(self.result))
        except ValueError:
            raise FieldValueError("SIM_CLOCK", "result", self.result, "0..5") from None

    @property
    def time_s(self) -> float:
        return self.time_us / 1e6

    def _fields(self) -> tuple[int, ...]:
        return (self.time_us, int(self.result))


MESSAGE_CLASSES: dict[int, type[Message]] = {
    int(cls.TYPE): cls
    for cls in (
        Hello,
        Arm,
        HelloSigned,
        MotorCmd,
        Heartbeat,
        SetRate,
        Ack,
        HelloAck,
        Status,
        Pose,
        HelloAckSigned,
        SimFault,
        SimReset,
        SimCurrent,
        SimLockstep,
        SimStep,
        SimClock,
    )
}

_RESULTS = tuple(Result)
_MODES = tuple(Mode)
for _cls in MESSAGE_CLASSES.values():
    _cls._BUILD = _make_builder(_cls)  # type: ignore[attr-defined]


def _unpacker(cls: type[Message]) -> Callable[[bytes], Message]:
    """cls.unpack as one plain function with everything it needs bound: decode's hot path."""
    size = cls.STRUCT.size
    unpack = cls.STRUCT.unpack
    from_fields = cls._from_fields
    name = cls.TYPE.name

    def unpack_payload(payload: bytes) -> Message:
        if len(payload) != size:
            raise PayloadLengthError(name, size, len(payload))
        return from_fields(unpack(payload))

    return unpack_payload


_UNPACKERS = {t: _unpacker(cls) for t, cls in MESSAGE_CLASSES.items()}


def buffer_readers(
    invalid: Callable[[bytes, int, int, ProtocolError], T],
) -> tuple[FrameReader[Message | T], ...]:
    """One reader per TYPE for `Decoder.scan`: each builds its message straight from the
    receive buffer (struct.unpack_from, no payload copy), or returns invalid(buffer, start,
    LEN, error) for a frame whose LEN, fields or TYPE break the spec."""

    def unknown(buf: bytes, start: int, length: int) -> Message | T:
        return invalid(buf, start, length, UnknownTypeError(buf[start + 4]))

    readers: list[FrameReader[Message | T]] = [unknown] * 256
    for type_, cls in MESSAGE_CLASSES.items():
        readers[type_] = _buffer_reader(cls, invalid)
    return tuple(readers)


def _buffer_reader(
    cls: type[Message], invalid: Callable[[bytes, int, int, ProtocolError], T]
) -> FrameReader[Message | T]:
    size = cls.STRUCT.size
    unpack_from = cls.STRUCT.unpack_from
    from_fields = cls._from_fields
    name = cls.TYPE.name
    offset = HEADER_SIZE

    def read(buf: bytes, start: int, length: int) -> Message | T:
        if length != size:
            return invalid(buf, start, length, PayloadLengthError(name, size, length))
        try:
            return from_fields(unpack_from(buf, start + offset))
        except ProtocolError as err:
            return invalid(buf, start, length, err)

    return read


def decode(frame: Frame) -> Message:
    """The typed message in a frame.

    Raises UnknownTypeError, PayloadLengthError or FieldValueError (all ProtocolError).
    """
    unpack = _UNPACKERS.get(frame.type)
    if unpack is None:
        raise UnknownTypeError(frame.type)
    return unpack(frame.payload)
