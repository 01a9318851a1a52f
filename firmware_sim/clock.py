"""Vehicle time against wall time.

The emulator's own clock is its tick count (vehicle time = ticks / tick_hz), so the same
firmware loop runs on a virtual clock in tests (driven by `Emulator.run_until`, as fast as
the CPU allows) and in real time on a pty, where this clock maps each tick's vehicle time
to the wall-clock instant it is due: --time-scale scales ticks, streams, the watchdog and
the UART's pacing together.
"""

from __future__ import annotations

import time


class ScaledClock:
    """Real time times K: the vehicle's clock of docs/protocol.md's time_scale."""

    def __init__(self, time_scale: float = 1.0) -> None:
        if time_scale <= 0:
            raise ValueError("time scale must be positive")
        self.time_scale = time_scale
        self._origin = time.monotonic()

    @classmethod
    def starting_at(cls, time_scale: float, vehicle_t: float) -> ScaledClock:
        """A clock that reads vehicle_t now: real time again after lockstep stood still."""
        clock = cls(time_scale)
        clock._origin -= vehicle_t / time_scale
        return clock

    def now(self) -> float:
        """Vehicle seconds since start."""
        return (time.monotonic() - self._origin) * self.time_scale

    def at(self, wall: float) -> float:
        """Vehicle time at the time.monotonic() reading `wall`."""
        return (wall - self._origin) * self.time_scale

    def wall_time_of(self, vehicle_t: float) -> float:
        """The time.monotonic() reading at which vehicle time reaches vehicle_t."""
        return self._origin + vehicle_t / self.time_scale
