"""Every in-band frame sent and received, with its times: frames.bin, binary as a MAVLink
tlog is, written as it goes, one write a frame (a crash loses nothing already written), and
read back on demand as the JSON records `scamp-station show --frames` prints.

Why binary: the link writes a record for every frame on the stream's loop, twice a command
period; a JSON line each was a third of what a session's recording cost (docs/benchmarks.md).
The record keeps the frame's type and payload, and decoding it again gives the message the
station had, so nothing is lost.

The file is the 8 bytes `SCAMPFL1`, then one record a frame (little-endian):

    kind u8      0 sent, 1 received; 2 and 3 the same for a frame that would not decode
    type u8      the frame's TYPE
    wall f64     the wall clock when it went or came (seconds since the epoch)
    vehicle f64  the vehicle's time then (seconds)
    seq i16      its SEQ number (-1: none)
    length u8    then the payload, as version 1 carries it (a signed frame's tag left off)
    error        only where it would not decode: u16 length, then the error, UTF-8
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import struct
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import protocol as p

MAGIC = b"SCAMPFL1"
FILE_NAME = "frames.bin"
SENT, RECEIVED, UNDECODABLE = 0, 1, 2
_RECORD = struct.Struct("<BBddhB")
_ERROR = struct.Struct("<H")
_DIRECTIONS = {"tx": SENT, "rx": RECEIVED}


class FrameLog:
    """`on_error(file name, error)`: a write failed (a full disk); the log stops there,
    every record before it whole."""

    def __init__(
        self,
        path: str | Path | None,
        on_error: Callable[[str, OSError], None] | None = None,
    ) -> None:
        self._path = Path(path) if path else None
        self._name = self._path.name if self._path else ""
        self._on_error = on_error
        self._fd: int | None = None
        self._whole = 0  # bytes of whole records written
        if self._path is not None:
            self._fd = os.open(self._path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            self._put(MAGIC)

    def write(
        self,
        direction: str,
        seq: int | None,
        message: p.Message | p.Undecodable,
        vehicle_t: float,
        payload: bytes,
    ) -> None:
        """One frame: `payload` is the message's, as version 1 carries it (an undecodable
        frame's own is taken from it)."""
        if self._fd is None:
            return
        kind, type_, tail = _DIRECTIONS[direction], 0, b""
        if isinstance(message, p.Undecodable):
            error = str(message.error).encode()
            kind |= UNDECODABLE
            type_, payload = message.frame.type, message.frame.payload
            tail = _ERROR.pack(len(error)) + error
        else:
            type_ = message.TYPE
        head = _RECORD.pack(
            kind, type_, time.time(), vehicle_t, -1 if seq is None else seq, len(payload)
        )
        self._put(head + payload + tail)

    def _put(self, data: bytes) -> None:
        assert self._fd is not None
        try:
            written = os.write(self._fd, data)
            if written != len(data):
                raise OSError(28, os.strerror(28))  # the disk took only part of it
            self._whole += written
        except OSError as err:
            self._give_up(err)

    def _give_up(self, err: OSError) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            with contextlib.suppress(OSError):  # a record the disk took only part of
                os.ftruncate(fd, self._whole)
            with contextlib.suppress(OSError):
                os.close(fd)
        if self._on_error is not None:
            self._on_error(self._name, err)

    def close(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                os.close(fd)
            except OSError as err:
                if self._on_error is not None:
                    self._on_error(self._name, err)


# --------------------------------------------------------------------------- reading
class FrameLogError(ValueError):
    """A file that is not a frame log."""


@dataclasses.dataclass(frozen=True, slots=True)
class LoggedFrame:
    """One record of a frame log, its message decoded again."""

    direction: str  # "tx" or "rx"
    seq: int | None
    message: p.Message | p.Undecodable
    wall: float
    vehicle_t: float

    def record(self) -> dict[str, object]:
        """The JSON record `show --frames` prints: the times, the direction and SEQ, then the
        message's name and fields (a field named like one of those, ACK's seq, prefixed
        with the message's name: ack_seq)."""
        record: dict[str, object] = {
            "wall": round(self.wall, 6),
            "vehicle_t": round(self.vehicle_t, 4),
            "dir": self.direction,
            "seq": self.seq,
        }
        described = describe(self.message)
        name = str(described["msg"])
        for key, value in described.items():
            record[f"{name.lower()}_{key}" if key in record else key] = value
        return record


@dataclasses.dataclass(frozen=True, slots=True)
class FrameLogContents:
    frames: list[LoggedFrame]
    cut_off: bool  # the last record is not whole (the session was cut off writing it)


def read(path: str | Path) -> FrameLogContents:
    """Every whole record of the frame log at `path` (a session folder, or the file)."""
    path = Path(path)
    if path.is_dir():
        path = path / FILE_NAME
    data = path.read_bytes()
    if not data.startswith(MAGIC):
        if MAGIC.startswith(data):  # cut off before its first record
            return FrameLogContents([], bool(data))
        raise FrameLogError(f"{path.name} is not a SCAMP frame log (no {MAGIC.decode()} header)")
    frames: list[LoggedFrame] = []
    at, end = len(MAGIC), len(data)
    while at < end:
        if end - at < _RECORD.size:
            return FrameLogContents(frames, True)
        kind, type_, wall, vehicle_t, seq, length = _RECORD.unpack_from(data, at)
        if kind > (RECEIVED | UNDECODABLE) or length > p.MAX_PAYLOAD or seq > 0xFF:
            raise FrameLogError(
                f"{path.name}: record {len(frames) + 1} is not a frame's (the file is damaged)"
            )
        at += _RECORD.size
        payload = data[at : at + length]
        at += length
        if len(payload) < length:
            return FrameLogContents(frames, True)
        frame = p.Frame(0 if seq < 0 else seq, type_, payload)
        message: p.Message | p.Undecodable
        if kind & UNDECODABLE:
            if end - at < _ERROR.size:
                return FrameLogContents(frames, True)
            (n,) = _ERROR.unpack_from(data, at)
            at += _ERROR.size
            if end - at < n:
                return FrameLogContents(frames, True)
            error = data[at : at + n].decode(errors="replace")
            at += n
            message = p.Undecodable(frame, p.ProtocolError(error))
        else:
            try:
                message = p.decode(frame)
            except p.ProtocolError as err:  # not this version's: said as undecodable
                message = p.Undecodable(frame, err)
        direction = "rx" if kind & RECEIVED else "tx"
        frames.append(LoggedFrame(direction, None if seq < 0 else seq, message, wall, vehicle_t))
    return FrameLogContents(frames, False)


def records(path: str | Path) -> Iterator[dict[str, object]]:
    """The frame log's records as JSON objects, in order (`show --frames`)."""
    for frame in read(path).frames:
        yield frame.record()


def describe(message: p.Message | p.Undecodable) -> dict[str, object]:
    if isinstance(message, p.Undecodable):
        return {
            "msg": f"0x{message.frame.type:02X}",
            "error": str(message.error),
            "payload": message.frame.payload.hex(),
        }
    return {"msg": message.TYPE.name, **_fields(message)}


def _fields(message: p.Message) -> dict[str, object]:
    """A message's fields as JSON takes them: enums by name, bytes (a nonce) in hex, tuples
    as lists, a message inside another (HELLO_ACK in HELLO_ACK_SIGNED) as its own fields."""
    fields: dict[str, object] = {}
    for name in _field_names(type(message)):
        value = getattr(message, name)
        if isinstance(value, p.Message):
            fields[name] = _fields(value)
        elif isinstance(value, bytes):
            fields[name] = value.hex()
        elif isinstance(value, tuple):  # as JSON gives it back: a list
            fields[name] = list(value)
        else:
            fields[name] = value.name if hasattr(value, "name") else value
    return fields


_FIELD_NAMES: dict[type[p.Message], tuple[str, ...]] = {}


def _field_names(kind: type[p.Message]) -> tuple[str, ...]:
    """A message type's fields, in order (dataclasses.fields, looked up once a type)."""
    names = _FIELD_NAMES.get(kind)
    if names is None:
        names = _FIELD_NAMES[kind] = tuple(f.name for f in dataclasses.fields(kind))
    return names
