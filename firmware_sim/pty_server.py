"""Serves an Emulator on a pseudo-terminal, ticking on absolute deadlines of the scaled clock."""

from __future__ import annotations

import contextlib
import math
import os
import pty
import select
import signal
import sys
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TextIO

import protocol as p
from protocol.out_of_band import OutOfBandSplitter
from protocol.vehicle import line_rate_bytes_per_s

from .clock import ScaledClock
from .emulator import Emulator
from .lockstep import Lockstep
from .pty_reader import PtyReader, read_what_came

# above time scale 1, and disarmed: the last 1 ms before a tick is polled. A park at time scale
# 2 polled 3 ms a tick (30 %, 3.1 s of CPU for 98 s of vehicle time) with its ticks' p99 as
# late as with 1 ms (1.3 s of CPU): 0.006 against 0.005 ms, on 2026-12-24
DEFAULT_SPIN_S = 0.001
SWITCH_INTERVAL_S = 0.0002
MAX_SPIN_FRACTION = 0.1  # of the wall-clock tick, above time scale 1
LATE_TICK_S = 0.001  # a tick later than this is recorded with its time
MAX_LATE_TICKS_KEPT = 100_000
# wall seconds a HELLO may wait at an engaged vehicle with no grant after it before the
# vehicle takes its sender for a station that does not know lockstep (every station says
# HELLO first; one in lockstep grants time next), and runs in real time again. Other frames
# may wait as long as they must: a station in lockstep stands still while it plans
LOCKSTEP_FALLBACK_S = 2.0
LOCKSTEP_POLL_S = 0.05  # how often an engaged vehicle with nothing to read checks to go on


def default_spin_s(wall_tick: float, time_scale: float, armed: bool = True) -> float:
    """Wall seconds polled before each tick: the whole tick in real time while armed (the
    firmware's own loop never sleeps, and the props' timing is what a station measures), a
    bounded share of it on a faster clock, where the station and its planner need the CPU
    more than the tick needs sub-ms precision, and while disarmed (a vehicle waiting for a
    station, or for one to engage its lockstep, has no props to time: polling the whole
    tick there cost a core for as long as it waited)."""
    if time_scale <= 1 and armed:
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
    """Owns the pty pair and the vehicle's loop, in real time or, once a station engages
    lockstep, on the time it grants; `serve()` returns when stop() is called.

    A vehicle that offers lockstep needs `reboot`, which makes it anew for each engagement."""

    def __init__(
        self,
        emulator: Emulator,
        link_path: str | None = None,
        spin_s: float | None = None,
        reboot: Callable[[], Emulator] | None = None,
    ) -> None:
        self.emulator = emulator
        if emulator.config.lockstep and reboot is None:
            raise ValueError("a vehicle that offers lockstep needs a way to reboot")
        self.lockstep = Lockstep(reboot) if reboot and emulator.config.lockstep else None
        self.splitter = OutOfBandSplitter() if self.lockstep else None
        self._waiting_since: float | None = None  # a HELLO in, and no grant since
        self._hello_watch = p.Decoder()  # finds a HELLO among in-band bytes while engaged
        # the last spin_s before a deadline is spent polling, not sleeping: a sleeping
        # process can wake tens of ms late on a loaded or virtual machine
        wall_tick = emulator.config.tick_s / emulator.config.time_scale
        given = spin_s is not None  # --spin-ms: the same armed or not
        if spin_s is None:
            spin_s = default_spin_s(wall_tick, emulator.config.time_scale)
        self.spin_s = min(spin_s, wall_tick)
        self._idle_spin_s = (
            self.spin_s
            if given
            else min(self.spin_s, default_spin_s(wall_tick, emulator.config.time_scale, False))
        )
        self.master, self._slave = pty.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        os.chmod(self.path, 0o600)
        os.set_blocking(self.master, False)
        self.link_path = link_path
        if link_path:
            try:
                if os.path.islink(link_path):
                    os.unlink(link_path)
                os.symlink(self.path, link_path)
            except OSError as err:
                self.link_path = None  # not ours to remove
                self.close()
                raise LinkPathError(
                    f"cannot make --link {link_path}: {err.strerror or err}"
                ) from None
        self.clock = ScaledClock(emulator.config.time_scale)
        self.jitter = TickJitter()
        self.bytes_unread = 0  # output dropped because nobody read the pty
        self.reader = self._new_reader()
        self._stop = False

    def stop(self, *_: object) -> None:
        self._stop = True

    def install_signal_handlers(self) -> None:
        signal.signal(signal.SIGINT, self.stop)
        signal.signal(signal.SIGTERM, self.stop)
        signal.signal(signal.SIGHUP, self.stop)

    def _new_reader(self) -> PtyReader:
        cfg = self.emulator.config
        return PtyReader(self.master, line_rate_bytes_per_s(cfg.baud) * cfg.time_scale)

    @property
    def engaged(self) -> bool:
        return self.lockstep is not None and self.lockstep.engaged

    def serve(self) -> None:
        # the reader stamps bytes as they come; while the loop polls it must not wait the
        # interpreter's default 5 ms for its turn
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        while not self._stop:
            if self.engaged:
                self._serve_lockstep()
            else:
                self._serve_real_time()

    def _serve_real_time(self) -> None:
        """Tick on the scaled clock's deadlines until stopped or a station engages lockstep."""
        tick_s = self.emulator.config.tick_s
        clock = self.clock
        if self.reader.ident is not None:  # a thread runs once: a new one after lockstep
            self.reader = self._new_reader()
        self.reader.start()
        try:
            while not self._stop:
                emu = self.emulator
                deadline = clock.wall_time_of(emu.tick_index * tick_s)
                if not self._wait_until(deadline):
                    break
                self.jitter.add(time.monotonic() - deadline, emu.tick_index * tick_s, deadline)
                for written, data in self.reader.arrived(by=deadline):
                    self._take_in(data, clock.at(written))
                if self.engaged:
                    break
                emu.tick()
        finally:
            self.reader.stop()
            self.reader.join(timeout=1.0)
        for _, data in self.reader.arrived(by=math.inf):  # written after the engaging frame
            self._take_in(data, self.clock.at(time.monotonic()))

    def _serve_lockstep(self) -> None:
        """Read the station's bytes as they come and run the vehicle only on the time it
        grants, until stopped or lockstep ends."""
        assert self.lockstep is not None
        while not self._stop and self.lockstep.engaged:
            try:
                ready, _, _ = select.select([self.master], [], [], LOCKSTEP_POLL_S)
            except InterruptedError:
                continue
            waiting = self._waiting_since
            if not ready:
                if waiting is not None and time.monotonic() - waiting > LOCKSTEP_FALLBACK_S:
                    self._leave_lockstep(
                        f"a HELLO waited {LOCKSTEP_FALLBACK_S:g} s (wall) with no grant "
                        "after it: its station does not know lockstep"
                    )
                continue
            data = read_what_came(self.master, 65536)
            if data:
                self._take_in(data, self.lockstep.now_s)

    def _take_in(self, data: bytes, at: float) -> None:
        """Bytes the station wrote at vehicle time `at`: in-band bytes to the vehicle's port,
        out-of-band frames (a vehicle that offers lockstep) to lockstep."""
        lockstep, splitter = self.lockstep, self.splitter
        if lockstep is None or splitter is None:
            self.emulator.receive(data, at)
            return
        for piece in splitter.feed(data):
            if isinstance(piece, bytes):
                if lockstep.engaged:  # written while the clock stood still
                    self.emulator.receive(piece, lockstep.now_s)
                    hello = any(f.type == p.MsgType.HELLO for f in self._hello_watch.feed(piece))
                    if hello and self._waiting_since is None:
                        self._waiting_since = time.monotonic()
                else:
                    self.emulator.receive(piece, at)
                continue
            was_engaged = lockstep.engaged
            self.emulator, out = lockstep.handle(piece, self.emulator)
            self._waiting_since = None
            if out:
                self._write_all(out)
            if was_engaged and not lockstep.engaged:
                self._resume_real_time()

    def _leave_lockstep(self, why: str) -> None:
        assert self.lockstep is not None
        self.lockstep.leave(why)
        sink = self.emulator.referee.sink
        if sink is not None:
            sink.write(f"scamp-sim: lockstep ended at t={self.lockstep.now_s:.3f} s: {why}\n")
            sink.flush()
        self._resume_real_time()

    def _resume_real_time(self) -> None:
        """The clock runs in real time again, from where lockstep left it."""
        assert self.lockstep is not None
        self._waiting_since = None
        self.clock = ScaledClock.starting_at(self.emulator.config.time_scale, self.lockstep.now_s)

    def _write_all(self, data: bytes) -> None:
        """Write every byte (lockstep's answers must all reach the station), waiting for
        the pty to take them."""
        view = memoryview(data)
        while view and not self._stop:
            try:
                n = os.write(self.master, view)
            except BlockingIOError:
                select.select([], [self.master], [], LOCKSTEP_POLL_S)
                continue
            view = view[n:]

    def _wait_until(self, deadline: float) -> bool:
        """Until the deadline, write what the vehicle's port puts on the line as it goes:
        sleep, then poll the last spin_s. Polling never sleeps (a sleeping process on a
        virtual machine can wake tens of ms late, even for a sleep of 0) but yields, so
        that the reader thread gets the interpreter when bytes come. False if the server
        was stopped first."""
        while not self._stop:
            now = time.monotonic()
            due = self._write_due(now)
            left = deadline - now
            if left <= 0:
                return True
            armed = self.emulator.mode is p.Mode.ARMED
            wait = left - (self.spin_s if armed else self._idle_spin_s)
            if due is not None:  # wake when the next frame out is whole on the line
                wait = min(wait, due - now)
            if wait > 0:
                time.sleep(wait)
            else:
                os.sched_yield()
        return False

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


class LinkPathError(p.ScampError):
    """--link names a path where the symlink to the pty cannot be made."""


def announce(path: str, out: TextIO = sys.stdout) -> None:
    """The first line on stdout, as stations and scripts expect it."""
    out.write(f"pty: {path}\n")
    out.flush()
