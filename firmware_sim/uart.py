"""The vehicle's serial port as SPEC.md's physical layer describes it.

Received bytes wait in a 256-byte queue that the firmware drains at the line rate;
bytes arriving while it is full are lost and counted as overruns. Outgoing bytes
leave no faster than the line rate (baud/10 bytes per second of vehicle time).
"""

from __future__ import annotations

from protocol.vehicle import line_rate_bytes_per_s

RX_QUEUE_SIZE = 256
TX_QUEUE_LIMIT = 1024


class _PacedQueue:
    """Bytes that leave a queue no faster than the line rate (credit accrues with time)."""

    __slots__ = ("_credit", "_rate", "buffer")

    def __init__(self, rate: float) -> None:
        self.buffer = bytearray()
        self._credit = 0.0
        self._rate = rate

    def release(self, dt: float) -> bytes:
        """The bytes the line carries during dt seconds; an idle line banks no credit."""
        if not self.buffer:
            self._credit = 0.0
            return b""
        self._credit += self._rate * dt
        n = int(self._credit)
        out = bytes(self.buffer[:n])
        del self.buffer[:n]
        self._credit = self._credit - len(out) if self.buffer else 0.0
        return out


class Uart:
    def __init__(self, baud: int) -> None:
        if baud <= 0:
            raise ValueError("baud must be positive")
        self.baud = baud
        self.rate = line_rate_bytes_per_s(baud)
        self._rx = _PacedQueue(self.rate)
        self._tx = _PacedQueue(self.rate)
        self.overruns = 0  # bytes lost because the receive queue was full
        self.tx_frames_dropped = 0  # frames the firmware could not queue for sending

    # receiving -------------------------------------------------------------
    def arrive(self, data: bytes) -> int:
        """Bytes reach the port. Returns how many were lost to a full queue."""
        rx = self._rx.buffer
        room = RX_QUEUE_SIZE - len(rx)
        if len(data) <= room:
            rx += data
            return 0
        rx += data[:room]
        lost = len(data) - room
        self.overruns += lost
        return lost

    def drain(self, dt: float) -> bytes:
        """What the firmware reads during dt seconds of vehicle time."""
        return self._rx.release(dt)

    # sending ---------------------------------------------------------------
    def queue_frame(self, frame: bytes) -> bool:
        """Queue a whole frame for sending; refuse it (and count) if the queue is full."""
        tx = self._tx.buffer
        if len(tx) + len(frame) > TX_QUEUE_LIMIT:
            self.tx_frames_dropped += 1
            return False
        tx += frame
        return True

    def transmit(self, dt: float) -> bytes:
        """The bytes that leave the port during dt seconds of vehicle time."""
        return self._tx.release(dt)
