"""Vehicle time. Everything in the emulator reads one clock, so --time-scale scales it all."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Vehicle time in seconds since start."""
        ...


class VirtualClock:
    """A clock that only moves when told to: tests run the firmware much faster than real time."""

    def __init__(self, start: float = 0.0) -> None:
        self._t = start

    def now(self) -> float:
        return self._t

    def advance_to(self, t: float) -> None:
        if t < self._t:
            raise ValueError(f"a clock cannot go back ({t} < {self._t})")
        self._t = t


class ScaledClock:
    """Real time times K: the vehicle's clock of SPEC.md's time_scale."""

    def __init__(self, time_scale: float = 1.0) -> None:
        if time_scale <= 0:
            raise ValueError("time scale must be positive")
        self.time_scale = time_scale
        self._origin = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._origin) * self.time_scale

    def wall_time_of(self, vehicle_t: float) -> float:
        """The time.monotonic() reading at which vehicle time reaches vehicle_t."""
        return self._origin + vehicle_t / self.time_scale
