"""Serves an Emulator on a pseudo-terminal, ticking on absolute deadlines of the scaled clock."""

from __future__ import annotations

import contextlib
import os
import pty
import signal
import sys
import time
import tty
from dataclasses import dataclass, field
from typing import TextIO

from protocol.vehicle import line_rate_bytes_per_s

from .clock import ScaledClock
from .emulator import Emulator
from .pty_reader import PtyReader

DEFAULT_SPIN_S = 0.006  # above time scale 1
SWITCH_INTERVAL_S = 0.0002
MAX_SPIN_FRACTION = 0.3  # of the wall-clock tick, above time scale 1
LATE_TICK_S = 0.001  # a tick later than this is recorded with its time
MAX_LATE_TICKS_KEPT = 100_000


def default_spin_s(wall_tick: float, time_scale: float) -> float:
    """Wall seconds polled before each tick: the whole tick in real time (the firmware's own
    loop never sleeps), a bounded share of it on a faster clock, where the station and its
    planner need the CPU more than the tick needs sub-ms precision."""
    if time_scale <= 1:
        return wall_tick
    return min(DEFAULT_SPIN_S, MAX_SPIN_FRACTION * wall_tick)


@dataclass(slots=True)
class TickJitter:
    """How late each tick started against its deadline, in wall-clock seconds; and, for the
    ticks later than LATE_TICK_S, when (so that a late tick can be set beside what else the
    machine did at that moment: a stall of the whole machine, a session's event)."""

    lateness: list[float] = field(default_factory=list)
    # (vehicle time of the tick, time.monotonic() of its deadline, lateness), late ticks only
    late_ticks: list[tuple[float, float, float]] = field(default_factory=list)
    max_kept: int = 1_000_000

    def add(self, late: float, vehicle_s: float = 0.0, deadline: float = 0.0) -> None:
        if len(self.lateness) < self.max_kept:
            self.lateness.append(late)
        if late > LATE_TICK_S and len(self.late_ticks) < MAX_LATE_TICKS_KEPT:
            self.late_ticks.append((vehicle_s, deadline, late))

    def late_ticks_json(self) -> list[dict[str, float]]:
        return [
            {"vehicle_s": round(v, 4), "monotonic_s": round(d, 6), "late_ms": round(1000 * x, 3)}
            for v, d, x in self.late_ticks
        ]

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
        cfg = emulator.config
        self.reader = PtyReader(self.master, line_rate_bytes_per_s(cfg.baud) * cfg.time_scale)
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
        # the reader stamps bytes as they come; while the loop polls it must not wait the
        # interpreter's default 5 ms for its turn
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self.reader.start()
        try:
            while not self._stop:
                deadline = clock.wall_time_of(emu.tick_index * tick_s)
                self._wait_until(deadline)
                if self._stop:
                    break
                self.jitter.add(time.monotonic() - deadline, emu.tick_index * tick_s, deadline)
                for written, data in self.reader.arrived(by=deadline):
                    emu.receive(data, clock.at(written))
                emu.tick()
        finally:
            self.reader.stop()
            self.reader.join(timeout=1.0)

    def _wait_until(self, deadline: float) -> None:
        """Until the deadline, write what the vehicle's port puts on the line as it goes:
        sleep, then poll the last spin_s. Polling never sleeps (a sleeping process on a
        virtual machine can wake tens of ms late, even for a sleep of 0) but yields, so
        that the reader thread gets the interpreter when bytes come."""
        while not self._stop:
            now = time.monotonic()
            due = self._write_due(now)
            left = deadline - now
            if left <= 0:
                return
            wait = left - self.spin_s
            if due is not None:  # wake when the next frame out is whole on the line
                wait = min(wait, due - now)
            if wait > 0:
                time.sleep(wait)
            else:
                os.sched_yield()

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
