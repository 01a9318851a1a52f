"""Out-of-band frames (TYPE 0xF3..0xFF) taken out of a byte stream before the line sees it.

Lockstep's frames (docs/protocol.md) take no time on the modelled line and no SEQ number:
each end lifts them out of the raw bytes it reads, and hands the rest, byte for byte and in
order, to the in-band receiver. The splitter looks only for whole out-of-band frames with a
good CRC, so an in-band frame the line damaged (a LEN that now claims the bytes after it,
say) can never swallow one. Bytes that may be the start of an out-of-band frame are held
until enough has come to tell; nothing else is held.
"""

from __future__ import annotations

from .crc import CRC_INIT, CRC_TABLE, crc16_raw
from .framing import (
    HEADER_SIZE,
    MAX_PAYLOAD,
    OVERHEAD,
    SYNC,
    SYNC1,
    Frame,
    frame_at,
    is_out_of_band,
)

Piece = bytes | Frame  # in-band bytes, or one out-of-band frame


class OutOfBandSplitter:
    """`feed(bytes)` returns, in stream order, in-band byte runs and out-of-band Frames."""

    __slots__ = ("_buf",)

    def __init__(self) -> None:
        self._buf = b""

    @property
    def held(self) -> int:
        """Bytes held back: they may begin an out-of-band frame."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[Piece]:
        buf = self._buf + data if self._buf else data
        pieces: list[Piece] = []
        emitted = 0  # buf[:emitted] has been handed out
        pos = 0
        end = len(buf)
        while True:
            start = buf.find(SYNC, pos)
            if start < 0:
                keep = end - 1 if end > emitted and buf[end - 1] == SYNC1 else end
                break
            if end - start < HEADER_SIZE:  # cannot tell its TYPE yet
                keep = start
                break
            length = buf[start + 2]
            if not is_out_of_band(buf[start + 4]) or length > MAX_PAYLOAD:
                pos = start + 1
                continue
            frame_end = start + OVERHEAD + length
            if frame_end > end:  # may be one: wait for the rest
                keep = start
                break
            if crc16_raw(memoryview(buf)[start + 2 : frame_end], CRC_INIT, CRC_TABLE):
                pos = start + 1  # not a frame after all: in-band bytes
                continue
            if start > emitted:
                pieces.append(buf[emitted:start])
            pieces.append(frame_at(buf, start, length))
            emitted = pos = frame_end
        if keep > emitted:
            pieces.append(buf[emitted:keep])
        self._buf = buf[keep:]
        return pieces
