"""The vehicle's health as the session sees it: STATUS in, a queue of typed events out (the
watchdog's FAILSAFE, a prop's health changing). No link in it: it is fed STATUS messages."""

from __future__ import annotations

import asyncio
from collections import deque
from dataclasses import dataclass
from typing import TypeVar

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
_E = TypeVar("_E", Failsafe, PropHealthChanged)


class HealthMonitor:
    """Reads each STATUS and queues what it says as events. A FAILSAFE is one event until the
    station re-arms (the STATUS frames after it that still say FAILSAFE are the same trip).
    The props' health is at most one event: the net change since the last one taken (a
    change while one waits is folded into it, in its place; a change back to where it started
    is no event). So the change taken is always to `prop_ok`, the latest health, and whoever
    takes an event decides on it alone."""

    def __init__(self) -> None:
        self.prop_ok = p.ALL_PROPS_OK
        self.failsafe: Failsafe | None = None  # the trip not yet answered by a re-ARM
        self.last_speeds: tuple[int, ...] | None = None  # the latest STATUS's prop speeds
        self._rearmed_at = -1.0
        self._events: deque[HealthEvent] = deque()
        self._news = asyncio.Event()

    def status(self, msg: p.Status) -> None:
        t = msg.time_ms / 1000.0
        self.last_speeds = msg.prop_speeds
        if msg.mode is p.Mode.FAILSAFE and self.failsafe is None and t > self._rearmed_at:
            self.failsafe = Failsafe(t)
            self._put(self.failsafe)
        if msg.prop_ok != self.prop_ok:
            self._changed(PropHealthChanged(t, self.prop_ok, msg.prop_ok))
            self.prop_ok = msg.prop_ok

    def rearmed(self, at: float) -> None:
        """The station armed the vehicle again at vehicle time `at`: the trip is answered,
        and a STATUS stamped before `at` that still says FAILSAFE is stale."""
        self.failsafe = None
        self._rearmed_at = at
        self._take(Failsafe)  # one trip is one event: at most one is queued

    def pending(self) -> HealthEvent | None:
        """The oldest event not yet taken, without waiting."""
        if not self._events:
            return None
        event = self._events.popleft()
        if not self._events:
            self._news.clear()
        return event

    def take_trip(self) -> Failsafe | None:
        """The watchdog's trip not yet taken, if any, leaving the other events queued."""
        return self._take(Failsafe)

    def take_change(self) -> PropHealthChanged | None:
        """The props' health's change not yet taken, if any, leaving the other events
        queued."""
        return self._take(PropHealthChanged)

    async def next(self) -> HealthEvent:
        while not self._events:
            await self._news.wait()
        event = self.pending()
        assert event is not None
        return event

    def _put(self, event: HealthEvent) -> None:
        self._events.append(event)
        self._news.set()

    def _changed(self, change: PropHealthChanged) -> None:
        """A change of prop_ok: folded into the one waiting, if any."""
        for i, waiting in enumerate(self._events):
            if isinstance(waiting, PropHealthChanged):
                if waiting.old == change.new:  # back to where it was when last taken
                    del self._events[i]
                    if not self._events:
                        self._news.clear()
                else:
                    self._events[i] = PropHealthChanged(waiting.t, waiting.old, change.new)
                return
        self._put(change)

    def _take(self, kind: type[_E]) -> _E | None:
        for i, event in enumerate(self._events):
            if isinstance(event, kind):
                del self._events[i]
                if not self._events:
                    self._news.clear()
                return event
        return None
