"""Reads what the station writes to the pty as soon as it comes, on a thread of its own, and
stamps it with the wall time it came.

The firmware loop ticks on deadlines and must know when each byte was written (the line
then takes its own time to carry it): a loop that read the pty itself learnt nothing of
what came while the machine stalled it, and had to guess. This thread waits in select()
and wakes the moment bytes come, so a stall of the loop leaves their stamps true. Only when
the reader itself was held up does a read bring several writes at once; they are then
presumed to have been written at the writer's recent pace, the last one just before the
read, none before the reader last looked.
"""

from __future__ import annotations

import errno
import os
import select
import threading
import time
from collections import deque

POLL_S = 0.05  # how often a reader with nothing to read checks that it should go on


class WriterPace:
    """The station's recent pace, bytes per wall second, bounded by the line rate (a real
    line carries no more)."""

    def __init__(self, line_rate: float, reads: int = 32) -> None:
        self.line_rate = line_rate
        self._reads: deque[tuple[float, int]] = deque(maxlen=reads)

    def add(self, at: float, n: int) -> None:
        self._reads.append((at, n))

    def rate(self) -> float:
        """Bytes per wall second; the line rate until a few reads have been seen."""
        if len(self._reads) < 4:
            return self.line_rate
        span = self._reads[-1][0] - self._reads[0][0]
        carried = sum(n for _, n in list(self._reads)[1:])
        if span <= 0 or carried <= 0:
            return self.line_rate
        return min(self.line_rate, carried / span)


SYNC = bytes((0xA5, 0x5A))  # docs/protocol.md: every frame starts so


def read_what_came(fd: int, size: int = 4096) -> bytes | None:
    """What the station wrote to the pty, or None when nothing can be read now (nothing
    there; or no process has the slave open, EIO, which it waits out for 1 ms)."""
    try:
        return os.read(fd, size)
    except BlockingIOError:
        return None
    except OSError as err:
        if err.errno != errno.EIO:
            raise
        time.sleep(0.001)
        return None


def presumed_writes(
    data: bytes, read_at: float, since: float, rate: float
) -> list[tuple[float, bytes]]:
    """(wall time written, bytes) for one read, a piece per frame (a station writes a frame
    at a time): the last was written just before the read, each earlier one as much
    earlier as the bytes after it took at the writer's pace, none before `since` (when the
    reader last looked)."""
    starts = [0]
    i = data.find(SYNC, 1)
    while i > 0:
        starts.append(i)
        i = data.find(SYNC, i + 1)
    pieces = []
    for j, start in enumerate(starts):
        end = starts[j + 1] if j + 1 < len(starts) else len(data)
        after = len(data) - end
        pieces.append((max(since, read_at - after / rate), data[start:end]))
    return pieces


class PtyReader(threading.Thread):
    """Stamps the station's bytes as they come; the loop takes them with `arrived`."""

    def __init__(self, fd: int, line_rate: float) -> None:
        super().__init__(name="pty-reader", daemon=True)
        self.fd = fd
        self.pace = WriterPace(line_rate)
        self._arrived: deque[tuple[float, bytes]] = deque()
        self._stopping = threading.Event()
        self._lock = threading.Lock()

    def stop(self) -> None:
        self._stopping.set()

    def arrived(self, by: float) -> list[tuple[float, bytes]]:
        """The (wall time written, bytes) pieces written by wall time `by`, oldest first,
        each given once."""
        out: list[tuple[float, bytes]] = []
        with self._lock:
            queue = self._arrived
            while queue and queue[0][0] <= by:
                out.append(queue.popleft())
        return out

    def run(self) -> None:
        since = time.monotonic()
        while not self._stopping.is_set():
            try:
                ready, _, _ = select.select([self.fd], [], [], POLL_S)
            except InterruptedError:
                continue
            except (OSError, ValueError):  # closed under us: the server is stopping
                return
            if not ready:
                since = time.monotonic()
                continue
            try:
                data = read_what_came(self.fd)
            except OSError as err:
                if err.errno == errno.EBADF:  # closed under us: the server is stopping
                    return
                raise
            read_at = time.monotonic()
            if not data:
                since = read_at
                continue
            pieces = presumed_writes(data, read_at, since, self.pace.rate())
            self.pace.add(read_at, len(data))
            with self._lock:
                self._arrived.extend(pieces)
            since = read_at
