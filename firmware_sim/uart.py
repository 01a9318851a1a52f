"""The vehicle's serial port as docs/protocol.md's physical layer describes it.

Each byte takes 10 bit times on the line (baud/10 bytes per second of vehicle time), back to
back from when it was written: a frame the station writes is whole at the vehicle only its
own length later, and a frame the vehicle sends is whole at the station only its own length
after it was queued (behind what was queued before it). Received bytes wait in a 256-byte
queue ahead of the firmware; a writer that keeps outrunning the line fills it, and bytes
arriving while it is full are lost and counted as overruns.
"""

from __future__ import annotations

import math
from collections import deque

from protocol.vehicle import line_rate_bytes_per_s

RX_QUEUE_SIZE = 256
TX_QUEUE_LIMIT = 1024


class LineDirection:
    """One direction of the line: bytes written at a time cross it one after another, each
    taking 1/rate, and can be taken off the far end once whole."""

    __slots__ = ("_chunks", "_free_at", "rate")

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self._chunks: deque[tuple[float, bytes]] = deque()  # (first byte starts, bytes)
        self._free_at = -math.inf  # when the line is done with the last byte written

    def backlog(self, at: float) -> int:
        """Bytes written but still to cross the line at time `at`."""
        if self._free_at <= at:
            return 0
        return math.ceil((self._free_at - at) * self.rate - 1e-9)

    def put(self, data: bytes, at: float) -> None:
        """Bytes written at time `at`: they start when the line is free."""
        start = max(at, self._free_at)
        self._chunks.append((start, data))
        self._free_at = start + len(data) / self.rate

    def take(self, until: float) -> bytes:
        """The bytes whole at the far end by time `until`, not taken before."""
        out = bytearray()
        chunks = self._chunks
        while chunks:
            start, data = chunks[0]
            n = min(len(data), math.floor((until - start) * self.rate + 1e-9))
            if n <= 0:
                break
            out += data[:n]
            if n < len(data):
                chunks[0] = (start + n / self.rate, data[n:])
                break
            chunks.popleft()
        return bytes(out)

    def next_whole(self) -> float | None:
        """When the first chunk not yet taken is whole at the far end (a chunk is one write:
        on the vehicle's side, one frame)."""
        if not self._chunks:
            return None
        start, data = self._chunks[0]
        return start + len(data) / self.rate


class Uart:
    def __init__(self, baud: int) -> None:
        if baud <= 0:
            raise ValueError("baud must be positive")
        self.baud = baud
        self.rate = line_rate_bytes_per_s(baud)
        self._rx = LineDirection(self.rate)
        self._tx = LineDirection(self.rate)
        self.overruns = 0  # bytes lost because the receive queue was full
        self.tx_frames_dropped = 0  # frames the firmware could not queue for sending

    # receiving -------------------------------------------------------------
    def arrive(self, data: bytes, at: float) -> int:
        """Bytes the station wrote at vehicle time `at`. Returns how many were lost to a full
        queue (the station kept writing faster than the line carries)."""
        room = RX_QUEUE_SIZE - self._rx.backlog(at)
        if len(data) <= room:
            self._rx.put(data, at)
            return 0
        kept = max(0, room)
        if kept:
            self._rx.put(data[:kept], at)
        lost = len(data) - kept
        self.overruns += lost
        return lost

    def drain(self, now: float) -> bytes:
        """What the firmware reads at vehicle time `now`: every byte that has crossed."""
        return self._rx.take(now)

    # sending ---------------------------------------------------------------
    def queue_frame(self, frame: bytes, now: float) -> bool:
        """Queue a whole frame for sending at vehicle time `now`; refuse it (and count) if
        the queue is full."""
        if self._tx.backlog(now) + len(frame) > TX_QUEUE_LIMIT:
            self.tx_frames_dropped += 1
            return False
        self._tx.put(frame, now)
        return True

    def transmit(self, until: float) -> bytes:
        """The bytes that have left the port by vehicle time `until`, not given before."""
        return self._tx.take(until)

    def next_frame_out(self) -> float | None:
        """Vehicle time the next frame still to be given is whole on the line."""
        return self._tx.next_whole()
