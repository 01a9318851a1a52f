"""Frames on the wire: `encode` builds one, `Decoder` finds them in a byte stream.

Nothing here touches a port (bytes in, frames out), in the manner of h11. The
receiving rules are docs/protocol.md's "Receiving" steps, to the letter:

1. scan for SYNC1 SYNC2, counting the bytes before it as dropped;
2. LEN > 48: discard only SYNC1, scan again;
3. wait for the whole frame; bad CRC: count it, discard only SYNC1, scan again;
4. a good CRC is delivered whatever its TYPE;
5. a SEQ jump from s to t counts (t - s - 1) mod 256 frames lost (out-of-band frames,
   TYPE 0xF3..0xFF, carry no SEQ number and are left out of this count).
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

from .crc import CRC_INIT, CRC_TABLE, crc16, crc16_raw
from .errors import FieldValueError

SYNC1 = 0xA5
SYNC2 = 0x5A
SYNC = bytes((SYNC1, SYNC2))
MAX_PAYLOAD = 48
HEADER_SIZE = 5  # SYNC1 SYNC2 LEN SEQ TYPE
CRC_SIZE = 2
OVERHEAD = HEADER_SIZE + CRC_SIZE
MAX_FRAME = OVERHEAD + MAX_PAYLOAD

_CRC = struct.Struct(">H")
T = TypeVar("T")
# reads what one good frame carries: (buffer, index of its SYNC1, LEN) -> a value
FrameReader = Callable[[bytes, int, int], T]


# TYPEs 0xF3..0xFF are out of band (docs/protocol.md, "Lockstep"): simulator control that
# takes no time on the modelled line and no SEQ number, so the receiver's loss count skips it
OUT_OF_BAND_FIRST = 0xF3


def is_out_of_band(type_: int) -> bool:
    return type_ >= OUT_OF_BAND_FIRST


class Direction(enum.Enum):
    """Who sends a TYPE: the station (0x01..0x7F, 0xF0..0xF7) or the vehicle (0x80..0xEF,
    and 0xF8..0xFF out of band)."""

    STATION_TO_VEHICLE = "station->vehicle"
    VEHICLE_TO_STATION = "vehicle->station"

    @classmethod
    def of_type(cls, type_: int) -> Direction:
        if 0x80 <= type_ <= 0xEF or type_ >= 0xF8:
            return cls.VEHICLE_TO_STATION
        return cls.STATION_TO_VEHICLE


@dataclass(frozen=True, slots=True)
class Frame:
    """One frame that arrived whole with a good CRC."""

    seq: int
    type: int
    payload: bytes

    def __post_init__(self) -> None:
        if not 0 <= self.seq <= 0xFF:
            raise FieldValueError("Frame", "seq", self.seq, "0..255")
        if not 0 <= self.type <= 0xFF:
            raise FieldValueError("Frame", "type", self.type, "0..255")
        if len(self.payload) > MAX_PAYLOAD:
            raise FieldValueError("Frame", "payload", len(self.payload), f"0..{MAX_PAYLOAD} bytes")

    @property
    def direction(self) -> Direction:
        return Direction.of_type(self.type)

    def to_bytes(self) -> bytes:
        return encode(self.seq, self.type, self.payload)


def encode(seq: int, type: int, payload: bytes = b"") -> bytes:
    """The wire bytes of one frame. Raises FieldValueError for a field the frame cannot carry."""
    if not 0 <= seq <= 0xFF:
        raise FieldValueError("Frame", "seq", seq, "0..255")
    if not 0 <= type <= 0xFF:
        raise FieldValueError("Frame", "type", type, "0..255")
    length = len(payload)
    if length > MAX_PAYLOAD:
        raise FieldValueError("Frame", "payload", length, f"0..{MAX_PAYLOAD} bytes")
    body = bytes((length, seq, type)) + payload
    return SYNC + body + _CRC.pack(crc16(body))


@dataclass(slots=True)
class LinkCounters:
    """What a receiver counts (docs/protocol.md): dropped bytes, CRC errors, frames lost by SEQ."""

    frames: int = 0
    dropped: int = 0
    crc_errors: int = 0
    lost: int = 0
    lost_by_direction: dict[Direction, int] = field(
        default_factory=lambda: {d: 0 for d in Direction}
    )


class Decoder:
    """A stream receiver: `feed(bytes)` returns the frames completed so far.

    It never raises on input. Counters (`dropped`, `crc_errors`, `lost`, and
    `lost_by_direction`, which keeps the SEQ of each direction apart so that one
    decoder can also watch both halves of a link) only ever grow.
    """

    __slots__ = ("_buf", "_expect_seq", "counters")

    def __init__(self) -> None:
        self._buf = b""
        self._expect_seq = [-1, -1]
        self.counters = LinkCounters()

    @property
    def dropped(self) -> int:
        return self.counters.dropped

    @property
    def crc_errors(self) -> int:
        return self.counters.crc_errors

    @property
    def lost(self) -> int:
        return self.counters.lost

    @property
    def lost_by_direction(self) -> dict[Direction, int]:
        return dict(self.counters.lost_by_direction)

    @property
    def buffered(self) -> int:
        """Bytes held while waiting for the rest of a frame."""
        return len(self._buf)

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        return self.scan(data, _FRAME_READERS)

    def feed_raw(self, data: bytes | bytearray | memoryview) -> list[bytes]:
        """Like `feed`, each good frame as its own bytes on the wire (SYNC to CRC), sliced
        from the buffer: what a recorder of the raw line wants, with nothing decoded."""
        return self.scan(data, _RAW_READERS)

    def forget_seq(self, direction: Direction) -> None:
        """Take the next SEQ from `direction` as it comes: its sender restarted (a vehicle
        that engaged lockstep restarts its counter at 0), so no frames were lost."""
        self._expect_seq[_DIRECTIONS.index(direction)] = -1

    def forget_partial(self) -> None:
        """Drop the start of a frame held for its rest: its sender restarted and will never
        send the rest (its next frame, read as that rest, would be a CRC error)."""
        self._buf = b""

    def scan(
        self, data: bytes | bytearray | memoryview, readers: Sequence[FrameReader[T]]
    ) -> list[T]:
        """The receiving rules, delivering readers[TYPE](buffer, start, LEN) for each good
        frame (`start` is the index of its SYNC1 in `buffer`).

        `feed` reads Frames; protocol.MessageDecoder reads typed messages straight from the
        buffer, with no payload copy and no second dispatch on TYPE.
        """
        buf = self._buf + bytes(data) if self._buf else bytes(data)
        frames: list[T] = []
        append = frames.append
        counters = self.counters
        expect = self._expect_seq  # next SEQ per direction [station, vehicle]; -1: none yet
        direction_of = _DIRECTION_INDEX
        view = memoryview(buf)
        find = buf.find
        at_sync = buf.startswith
        crc, init, table = crc16_raw, CRC_INIT, CRC_TABLE
        end = len(buf)
        pos = 0
        dropped = 0
        while True:
            # back-to-back frames are the common case: look before searching
            if not at_sync(SYNC, pos):
                start = find(SYNC, pos)
                if start < 0:
                    # Nothing can start before the last byte, and that one only if it is SYNC1.
                    keep_from = end - 1 if end > pos and buf[end - 1] == SYNC1 else end
                    dropped += keep_from - pos
                    pos = keep_from
                    break
                dropped += start - pos
                pos = start
            if end - pos < 3:
                break
            length = buf[pos + 2]
            if length > MAX_PAYLOAD:
                dropped += 1
                pos += 1
                continue
            frame_end = pos + OVERHEAD + length
            if frame_end > end:
                break
            # a CRC without reflection or final xor leaves 0 when run over its own value too
            if crc(view[pos + 2 : frame_end], init, table):
                counters.crc_errors += 1
                dropped += 1
                pos += 1
                continue
            seq = buf[pos + 3]
            type_ = buf[pos + 4]
            append(readers[type_](buf, pos, length))
            pos = frame_end
            if type_ >= OUT_OF_BAND_FIRST:
                continue
            # step 5: loss from SEQ, each direction on its own
            d = direction_of[type_]
            expected = expect[d]
            if seq != expected and expected >= 0:
                gap = (seq - expected) & 0xFF
                counters.lost += gap
                counters.lost_by_direction[_DIRECTIONS[d]] += gap
            expect[d] = (seq + 1) & 0xFF
        view.release()
        self._buf = buf[pos:] if pos < end else b""
        counters.dropped += dropped
        counters.frames += len(frames)
        return frames


_DIRECTIONS = (Direction.STATION_TO_VEHICLE, Direction.VEHICLE_TO_STATION)
_DIRECTION_INDEX = tuple(_DIRECTIONS.index(Direction.of_type(t)) for t in range(256))
_new_frame = object.__new__
_set_seq = Frame.__dict__["seq"].__set__
_set_type = Frame.__dict__["type"].__set__
_set_payload = Frame.__dict__["payload"].__set__


def frame_at(buf: bytes, start: int, length: int) -> Frame:
    """The Frame whose SYNC1 is at buf[start], from fields the decoder has already checked
    (skips __post_init__)."""
    frame: Frame = _new_frame(Frame)
    _set_seq(frame, buf[start + 3])
    _set_type(frame, buf[start + 4])
    _set_payload(frame, buf[start + HEADER_SIZE : start + HEADER_SIZE + length])
    return frame


_FRAME_READERS: tuple[FrameReader[Frame], ...] = (frame_at,) * 256


def _raw_frame(buf: bytes, start: int, length: int) -> bytes:
    return buf[start : start + OVERHEAD + length]


_RAW_READERS: tuple[FrameReader[bytes], ...] = (_raw_frame,) * 256
