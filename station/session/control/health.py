"""The vehicle's health as the session sees it: STATUS in, a queue of typed events out (the
watchdog's FAILSAFE, a prop's health changing). No link in it: it is fed STATUS messages."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass

import protocol as p
from protocol.vehicle import N_PROPS


@dataclass(frozen=True, slots=True)
class Failsafe:
    """The vehicle reported FAILSAFE (its watchdog tripped; props stopped) at vehicle time t."""

    t: float


def failed_and_recovered(old: int, new: int) -> tuple[list[int], list[int]]:
    """The props (from 1) that failed and those that recovered from health `old` to `new`
    (STATUS's prop_ok bits)."""
    failed = [i + 1 for i in range(N_PROPS) if old >> i & 1 and not new >> i & 1]
    recovered = [i + 1 for i in range(N_PROPS) if new >> i & 1 and not old >> i & 1]
    return failed, recovered


@dataclass(frozen=True, slots=True)
class PropHealthChanged:
    """STATUS's prop_ok changed from `old` to `new` at vehicle time t."""

    t: float
    old: int
    new: int

    @property
    def failed(self) -> list[int]:
        return failed_and_recovered(self.old, self.new)[0]

    @property
    def recovered(self) -> list[int]:
        return failed_and_recovered(self.old, self.new)[1]


HealthEvent = Failsafe | PropHealthChanged


class HealthMonitor:
    """Reads each STATUS. A FAILSAFE is one event until the station re-arms (the STATUS
    frames after it that still say FAILSAFE are the same trip); each change of prop_ok is
    one event. `prop_ok` is always the latest health."""

    def __init__(self) -> None:
        self.prop_ok = p.ALL_PROPS_OK
        self.failsafe: Failsafe | None = None  # the trip not yet answered by a re-ARM
        self.last_speeds: tuple[int, ...] | None = None  # the latest STATUS's prop speeds
        self._rearmed_at = -1.0
        self._events: asyncio.Queue[HealthEvent] = asyncio.Queue()

    def status(self, msg: p.Status) -> None:
        t = msg.time_ms / 1000.0
        self.last_speeds = msg.prop_speeds
        if msg.mode is p.Mode.FAILSAFE and self.failsafe is None and t > self._rearmed_at:
            self.failsafe = Failsafe(t)
            self._events.put_nowait(self.failsafe)
        if msg.prop_ok != self.prop_ok:
            event = PropHealthChanged(t, self.prop_ok, msg.prop_ok)
            self.prop_ok = msg.prop_ok
            self._events.put_nowait(event)

    def rearmed(self, at: float) -> None:
        """The station armed the vehicle again at vehicle time `at`: the trip is answered,
        and a STATUS stamped before `at` that still says FAILSAFE is stale."""
        self.failsafe = None
        self._rearmed_at = at
        self._keep(lambda e: not isinstance(e, Failsafe))

    def adopted(self, prop_ok: int) -> None:
        """Level 2 took the authority for `prop_ok`: the changes that led to it are answered."""
        if prop_ok == self.prop_ok:
            self._keep(lambda e: not isinstance(e, PropHealthChanged))

    def pending(self) -> HealthEvent | None:
        """The oldest event not yet taken, without waiting."""
        try:
            return self._events.get_nowait()
        except asyncio.QueueEmpty:
            return None

    async def next(self) -> HealthEvent:
        return await self._events.get()

    def _keep(self, wanted: Callable[[HealthEvent], bool]) -> None:
        kept = []
        while (e := self.pending()) is not None:
            if wanted(e):
                kept.append(e)
        for e in kept:
            self._events.put_nowait(e)
