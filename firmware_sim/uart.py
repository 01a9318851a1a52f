"""The vehicle's serial port as SPEC.md's physical layer describes it.

Received bytes wait in a 256-byte queue that the firmware drains at the line rate;
bytes arriving while it is full are lost and counted as overruns. Outgoing bytes
leave no faster than the line rate (baud/10 bytes per second of vehicle time).
"""

from __future__ import annotations

from protocol.vehicle import line_rate_bytes_per_s

RX_QUEUE_SIZE = 256
TX_QUEUE_LIMIT = 1024


class Uart:
    def __init__(self, baud: int) -> None:
        if baud <= 0:
            raise ValueError("baud must be positive")
        self.baud = baud
        self.rate = line_rate_bytes_per_s(baud)
        self._rx = bytearray()
        self._tx = bytearray()
        self._rx_credit = 0.0
        self._tx_credit = 0.0
        self.overruns = 0  # bytes lost because the receive queue was full
        self.tx_frames_dropped = 0  # frames the firmware could not queue for sending

    # receiving -------------------------------------------------------------
    def arrive(self, data: bytes) -> int:
        """Bytes reach the port. Returns how many were lost to a full queue."""
        room = RX_QUEUE_SIZE - len(self._rx)
        if len(data) <= room:
            self._rx += data
            return 0
        self._rx += data[:room]
        lost = len(data) - room
        self.overruns += lost
        return lost

    def drain(self, dt: float) -> bytes:
        """What the firmware reads during dt seconds of vehicle time."""
        if not self._rx:
            self._rx_credit = 0.0
            return b""
        self._rx_credit += self.rate * dt
        n = int(self._rx_credit)
        if n <= 0:
            return b""
        out = bytes(self._rx[:n])
        del self._rx[:n]
        self._rx_credit -= len(out)
        if not self._rx:
            self._rx_credit = 0.0
        return out

    # sending ---------------------------------------------------------------
    def queue_frame(self, frame: bytes) -> bool:
        """Queue a whole frame for sending; refuse it (and count) if the queue is full."""
        if len(self._tx) + len(frame) > TX_QUEUE_LIMIT:
            self.tx_frames_dropped += 1
            return False
        self._tx += frame
        return True

    def transmit(self, dt: float) -> bytes:
        """The bytes that leave the port during dt seconds of vehicle time."""
        if not self._tx:
            self._tx_credit = 0.0
            return b""
        self._tx_credit += self.rate * dt
        n = int(self._tx_credit)
        out = bytes(self._tx[:n])
        del self._tx[:n]
        self._tx_credit -= len(out)
        if not self._tx:
            self._tx_credit = 0.0
        return out

    @property
    def tx_pending(self) -> int:
        return len(self._tx)

    def clear(self) -> None:
        self._rx.clear()
        self._tx.clear()
