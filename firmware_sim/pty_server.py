"""Serves an Emulator on a pseudo-terminal, ticking on absolute deadlines of the scaled clock."""

from __future__ import annotations

import contextlib
import errno
import math
import os
import pty
import select
import signal
import sys
import time
import tty
from collections import deque
from dataclasses import dataclass, field
from typing import TextIO

from protocol.vehicle import line_rate_bytes_per_s

from .clock import ScaledClock
from .emulator import Emulator

DEFAULT_SPIN_S = 0.006  # above time scale 1
MAX_SPIN_FRACTION = 0.3  # of the wall-clock tick, above time scale 1


def default_spin_s(wall_tick: float, time_scale: float) -> float:
    """Wall seconds polled before each tick: the whole tick in real time (the firmware's own
    loop never sleeps), a bounded share of it on a faster clock, where the station and its
    planner need the CPU more than the tick needs sub-ms precision."""
    if time_scale <= 1:
        return wall_tick
    return min(DEFAULT_SPIN_S, MAX_SPIN_FRACTION * wall_tick)


@dataclass(slots=True)
class TickJitter:
    """How late each tick started against its deadline, in wall-clock seconds."""

    lateness: list[float] = field(default_factory=list)
    max_kept: int = 1_000_000

    def add(self, late: float) -> None:
        if len(self.lateness) < self.max_kept:
            self.lateness.append(late)

    def percentiles_ms(self) -> dict[str, float]:
        if not self.lateness:
            return {"p50": 0.0, "p99": 0.0, "max": 0.0, "n": 0}
        xs = sorted(self.lateness)
        n = len(xs)
        return {
            "p50": 1000 * xs[n // 2],
            "p99": 1000 * xs[min(n - 1, int(0.99 * n))],
            "max": 1000 * xs[-1],
            "n": n,
        }


@dataclass(slots=True)
class LateBytes:
    """Bytes the loop found only after a tick's deadline had passed: it was stalled, so they
    arrived at unknown times since it last looked. They are presumed to have come at the
    writer's recent pace and to end when they were read: a station streaming through the
    stall wrote them one by one all along, while a station stalled with the emulator (a
    machine that stalls both) wrote only the few it sent on waking, just before they were
    read. They are handed to the firmware tick by tick as their presumed arrival passes, so
    that a tick run late sees what had come by its own time, not what came after it."""

    data: bytes
    since: float  # wall time the pty was last seen empty
    read_at: float  # wall time these bytes were read
    rate: float = math.inf  # the writer's recent pace, bytes per wall second
    given: int = 0

    @property
    def start(self) -> float:
        """Presumed arrival of the first byte: the writer's pace back from the read, but not
        before the pty was last seen empty."""
        return max(self.since, self.read_at - len(self.data) / self.rate)

    def written_at(self, i: int) -> float:
        """Presumed wall time byte i was written."""
        return self.start + (self.read_at - self.start) * i / len(self.data)

    def due(self, deadline: float) -> bytes:
        """The bytes presumed to have arrived by `deadline` and not handed over yet."""
        start = self.start
        span = self.read_at - start
        if deadline >= self.read_at or span <= 0:
            n = len(self.data)
        else:
            n = int(len(self.data) * max(0.0, deadline - start) / span)
        out = self.data[self.given : max(self.given, n)]
        self.given = max(self.given, n)
        return out

    @property
    def done(self) -> bool:
        return self.given >= len(self.data)


class WriterPace:
    """The pace at which the peer's bytes arrived in the loop's recent on-time reads, bounded
    by the line rate (a real line carries no more)."""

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


class PtyServer:
    """Owns the pty pair and the real-time loop; `serve()` returns when stop() is called."""

    def __init__(
        self, emulator: Emulator, link_path: str | None = None, spin_s: float | None = None
    ) -> None:
        self.emulator = emulator
        # the last spin_s before a deadline is spent polling, not sleeping: a sleeping
        # process can wake tens of ms late on a loaded or virtual machine
        wall_tick = emulator.config.tick_s / emulator.config.time_scale
        if spin_s is None:
            spin_s = default_spin_s(wall_tick, emulator.config.time_scale)
        self.spin_s = min(spin_s, wall_tick)
        self.master, self._slave = pty.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        os.chmod(self.path, 0o600)
        os.set_blocking(self.master, False)
        self.link_path = link_path
        if link_path:
            if os.path.islink(link_path):
                os.unlink(link_path)
            os.symlink(self.path, link_path)
        self.clock = ScaledClock(emulator.config.time_scale)
        self.jitter = TickJitter()
        self.bytes_unread = 0  # output dropped because nobody read the pty
        self._late: list[LateBytes] = []
        cfg = emulator.config
        self._pace = WriterPace(line_rate_bytes_per_s(cfg.baud) * cfg.time_scale)
        self._seen_empty = time.monotonic()  # when the pty was last found empty (or drained)
        self._stop = False

    def stop(self, *_: object) -> None:
        self._stop = True

    def install_signal_handlers(self) -> None:
        signal.signal(signal.SIGINT, self.stop)
        signal.signal(signal.SIGTERM, self.stop)

    def serve(self) -> None:
        emu = self.emulator
        tick_s = emu.config.tick_s
        clock = self.clock
        while not self._stop:
            deadline = clock.wall_time_of(emu.tick_index * tick_s)
            self._read_until(deadline)
            if self._stop:
                break
            self.jitter.add(time.monotonic() - deadline)
            self._hand_over_late(deadline)
            emu.tick()

    def _read_until(self, deadline: float) -> None:
        """Read what arrives until the deadline; at least look once, even when the deadline
        has passed (a tick run late must still see the bytes that came in time)."""
        first = True
        while not self._stop:
            now = time.monotonic()
            due = self._write_due(now)
            timeout = deadline - now
            if timeout <= 0 and not first:
                return
            first = False
            wait = max(0.0, timeout - self.spin_s) if timeout > self.spin_s else 0.0
            if due is not None:  # wake when the next frame out is whole on the line
                wait = min(wait, max(0.0, due - now))
            try:
                ready, _, _ = select.select([self.master], [], [], wait)
            except InterruptedError:
                continue
            if not ready:
                self._seen_empty = time.monotonic()
            else:
                try:
                    data = os.read(self.master, 4096)
                except BlockingIOError:
                    continue
                except OSError as err:  # EIO: no process has the slave open right now
                    if err.errno != errno.EIO:
                        raise
                    time.sleep(min(0.001, max(0.0, deadline - time.monotonic() - self.spin_s)))
                    continue
                if data:
                    read_at = time.monotonic()
                    if read_at > deadline or self._late:
                        rate = self._pace.rate()
                        self._late.append(LateBytes(data, self._seen_empty, read_at, rate))
                    else:
                        self._pace.add(read_at, len(data))
                        self.emulator.receive(data, self.clock.at(read_at))
                    self._seen_empty = read_at

    def _hand_over_late(self, deadline: float) -> None:
        """Give the firmware the late-read bytes that had arrived by this tick's deadline."""
        while self._late:
            late = self._late[0]
            first = late.given
            data = late.due(deadline)
            if data:
                self.emulator.receive(data, self.clock.at(late.written_at(first)))
            if not late.done:
                return
            self._late.pop(0)

    def _write_due(self, now: float) -> float | None:
        """Write what the vehicle's port has put on the line by wall time `now`, byte by byte
        as a real line delivers it (not a tick's worth at once, which would reach the station
        early); returns the wall time the next frame out is whole, if any."""
        emu = self.emulator
        out = emu.take_output(self.clock.at(now))
        if out:
            self._write(out)
        due = emu.next_output_due()
        return None if due is None else self.clock.wall_time_of(due)

    def _write(self, data: bytes) -> None:
        try:
            n = os.write(self.master, data)
        except BlockingIOError:
            n = 0
        self.bytes_unread += len(data) - n

    def close(self) -> None:
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self.link_path and os.path.islink(self.link_path):
            os.unlink(self.link_path)


def announce(path: str, out: TextIO = sys.stdout) -> None:
    """The first line on stdout, as stations and scripts expect it."""
    out.write(f"pty: {path}\n")
    out.flush()
