"""Bytes in, typed messages out: the receiving rules and decode() in one pass.

The same scan as `Decoder.feed`, but each good frame becomes its message at once (or an
`Undecodable` event carrying the frame and the ProtocolError), the shape of pymavlink's
parse_buffer and of what a station's reader wants.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ProtocolError
from .framing import Decoder, Frame, LinkCounters, frame_at
from .messages import Message, buffer_readers


@dataclass(frozen=True, slots=True)
class Undecodable:
    """A frame with a good CRC whose content breaks the spec (wrong LEN, bad field, TYPE)."""

    frame: Frame
    error: ProtocolError


def _undecodable(buf: bytes, start: int, length: int, error: ProtocolError) -> Undecodable:
    return Undecodable(frame_at(buf, start, length), error)


_READERS = buffer_readers(_undecodable)


class MessageDecoder:
    """A stream receiver that returns typed messages; never raises on input."""

    __slots__ = ("decoder",)

    def __init__(self) -> None:
        self.decoder = Decoder()

    @property
    def counters(self) -> LinkCounters:
        return self.decoder.counters

    def feed(self, data: bytes | bytearray | memoryview) -> list[Message | Undecodable]:
        return self.decoder.scan(data, _READERS)
