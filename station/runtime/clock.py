"""Vehicle time as the station sees it, so that every station timer means the same at any
time scale: K times the wall clock, offset to the vehicle's own time_ms (STATUS, POSE).

The offset is the largest of the recent (time_ms - K * wall) samples: a frame is stamped
before it travels, so the least delayed sample is the best estimate of the vehicle's clock.
"""

from __future__ import annotations

import asyncio
import time
from collections import deque
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, TypeVar

from scamp_cli.json_documents import JsonObject

if TYPE_CHECKING:
    from .lockstep import LockstepLoop, LockstepStats

T = TypeVar("T")

# wall seconds a real-time wait allows beyond its vehicle time: a loaded machine holds a
# process back now and then, and an answer that comes that late is still an answer
WAIT_ALLOWANCE_S = 0.2


@dataclass(frozen=True, slots=True)
class ClockRecord:
    """How a session kept vehicle time, for summary.json's `clock`: the clock's kind and its
    time scale (real time) or a plan's cost (lockstep); how the vehicle was granted its time
    (lockstep); the vehicle seconds flown."""

    kind: str
    time_scale: float | None = None
    plan_s: float | None = None
    lockstep: LockstepStats | None = None
    vehicle_s: float | None = None

    def summary(self) -> JsonObject:
        out: JsonObject = {"kind": self.kind}
        if self.time_scale is not None:
            out["time_scale"] = self.time_scale
        if self.plan_s is not None:
            out["plan_s"] = self.plan_s
        if self.lockstep is not None:
            out |= asdict(self.lockstep)
        out["vehicle_s"] = self.vehicle_s
        return out


class VehicleClock:
    def __init__(self, time_scale: float = 1.0, window: int = 30) -> None:
        self.time_scale = float(time_scale)
        self._origin = time.monotonic()
        self._samples: deque[float] = deque(maxlen=window)
        self._offset: float | None = None

    def set_time_scale(self, k: float) -> None:
        self.time_scale = float(k)
        self._samples.clear()
        self._offset = None

    def _scaled_wall(self, mono: float | None = None) -> float:
        return ((time.monotonic() if mono is None else mono) - self._origin) * self.time_scale

    def observe(self, vehicle_ms: int, received_at: float | None = None) -> None:
        """A vehicle timestamp (ms) that arrived at monotonic time received_at."""
        self._samples.append(vehicle_ms / 1000.0 - self._scaled_wall(received_at))
        self._offset = max(self._samples)

    @property
    def synced(self) -> bool:
        return self._offset is not None

    def now(self) -> float:
        """Vehicle seconds (the station's best estimate)."""
        return self._scaled_wall() + (self._offset or 0.0)

    kind = "real-time"
    #: wall seconds a silence may last beyond its vehicle time before the link is lost
    stall_allowance_s = 1.0

    def wall_delay(self, vehicle_seconds: float) -> float:
        return vehicle_seconds / self.time_scale

    def timeout(self, vehicle_seconds: float) -> float:
        """The loop seconds to wait for an answer due within `vehicle_seconds`."""
        return self.wall_delay(vehicle_seconds) + WAIT_ALLOWANCE_S

    async def compute(self, work: asyncio.Future[T]) -> T:
        """Work done outside the loop (a plan in a worker process): in real time it takes
        what it takes."""
        return await work

    def describe(self) -> ClockRecord:
        return ClockRecord(self.kind, time_scale=self.time_scale)

    async def sleep(self, vehicle_seconds: float) -> None:
        if vehicle_seconds > 0:
            await asyncio.sleep(vehicle_seconds / self.time_scale)

    async def sleep_until(self, vehicle_t: float, spin_s: float = 0.0) -> None:
        """Sleep to an absolute vehicle time: deadlines do not drift over a long session.

        With spin_s (wall seconds), the last stretch is spent yielding to the loop instead of
        sleeping: a sleeping process can wake tens of ms late on a virtual machine."""
        while True:
            left = (vehicle_t - self.now()) / self.time_scale
            if left <= 0:
                return
            await asyncio.sleep(left - spin_s if left > spin_s else 0)


class LockstepClock(VehicleClock):
    """The vehicle's clock in lockstep: the event loop's own time (a LockstepLoop engaged on
    this vehicle), exact, with nothing to estimate and no wall clock in it."""

    kind = "lockstep"
    stall_allowance_s = 0.0

    def __init__(self, plan_s: float, loop: LockstepLoop) -> None:
        super().__init__(1.0)
        self.plan_s = plan_s  # vehicle seconds a plan costs
        self._loop = loop  # the loop engaged on this vehicle

    @property
    def synced(self) -> bool:
        return True  # the loop's time is the vehicle's: nothing to estimate

    def observe(self, vehicle_ms: int, received_at: float | None = None) -> None:
        pass

    def now(self) -> float:
        return self._loop.vehicle_time()

    def timeout(self, vehicle_seconds: float) -> float:
        return vehicle_seconds

    async def sleep_until(self, vehicle_t: float, spin_s: float = 0.0) -> None:
        left = vehicle_t - self.now()
        if left > 0:
            await asyncio.sleep(left)

    async def compute(self, work: asyncio.Future[T]) -> T:
        """Work done outside the loop costs exactly plan_s of vehicle time: the
        vehicle runs on meanwhile (drifting in a current while the station thinks), and
        time stands still at the end until the work is done, however long the machine
        takes for it."""
        loop = self._loop
        if loop.stepper is not None:
            loop.stepper.hold(loop.time() + self.plan_s, work)
        await asyncio.sleep(self.plan_s)
        return await work

    def describe(self) -> ClockRecord:
        return ClockRecord(self.kind, plan_s=self.plan_s)
