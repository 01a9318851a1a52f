"""One flight: a plan's 8-bit commands streamed on their deadlines, until the script and the
props' settling are over or the vehicle's health says otherwise. The flight is the only
writer of the stream's source: between flights it holds every prop at zero."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from protocol.vehicle import N_PROPS

from ...planning.actuators import VehiclePlan
from ...runtime.clock import VehicleClock
from ...runtime.streamer import CommandStreamer
from .health import Failsafe, HealthMonitor, PropHealthChanged

ZERO = (0,) * N_PROPS


@dataclass(frozen=True, slots=True)
class Flown:
    """The script ran to its end and the props settled."""


@dataclass(frozen=True, slots=True)
class CutShort:
    """The vehicle's watchdog tripped during the flight. `rest`: what was left of the plan
    when it tripped (None: the script had been flown whole, the props were spinning down)."""

    trip: Failsafe
    rest: VehiclePlan | None


@dataclass(frozen=True, slots=True)
class HealthChanged:
    """A prop's health changed from the health the plan was made for: Level 2's turn."""

    change: PropHealthChanged


FlightOutcome = Flown | CutShort | HealthChanged


class FlightStopped(Exception):
    """The link closed, or the folder stopped taking the record, during a flight."""


class Flight:
    """Streams plans through `streamer`. `stops`: events that end a flight at once (the link
    closed, the folder failed); the flight raises FlightStopped and the caller says why."""

    def __init__(
        self,
        streamer: CommandStreamer,
        clock: VehicleClock,
        health: HealthMonitor,
        stops: tuple[asyncio.Event, ...],
        settle_s: float,
    ) -> None:
        self.streamer = streamer
        self.clock = clock
        self.health = health
        self.stops = stops
        self.settle_s = settle_s  # after the last command: the props' settling, the line
        self.under_way: tuple[float, float] | None = None  # (start, t_f) of the flight
        #: the speeds props are held at where no plan asks otherwise (props held against a
        #: stuck one: stuck.py), or None: every prop at zero
        self.rest: tuple[float, ...] | None = None
        self._resting: Callable[[float], tuple[float, ...]] = _holding
        self.hold()

    def hold(self) -> None:
        """Every prop at rest: at zero, or as `hold_at` last said."""
        self.streamer.hand(self._resting)

    def hold_at(self, rest: tuple[float, ...] | None) -> None:
        """From now on, hold the props at `rest` (command units, None: zero) between flights,
        and add it to every flight's commands."""
        self.rest = rest
        if rest is None:
            self._resting = _holding
        else:
            self._resting = lambda t: rest
        self.hold()

    def start_after(self, t: float) -> float:
        """The first stream deadline at or after t, and at least two periods from now."""
        return self.streamer.start_after(t)

    async def fly(
        self, plan: VehiclePlan, start: float, answers: Callable[[PropHealthChanged], bool]
    ) -> FlightOutcome:
        """Stream `plan` from the deadline `start`. `answers`: whether a change of the props'
        health is one the plan was not made for (Level2.answers); such a change ends the
        flight."""
        cmds, rate, n = plan.commands, self.streamer.rate_hz, len(plan.commands)
        held = cmds if self.rest is None else cmds + np.array(self.rest)
        resting = self._resting

        def source(t: float) -> tuple[float, ...]:
            k = round((t - start) * rate)
            return tuple(held[k].tolist()) if 0 <= k < n else resting(t)

        self.under_way = (start, plan.script.t_f)
        end = asyncio.ensure_future(self.clock.sleep_until(start + plan.script.t_f + self.settle_s))
        stopped = [asyncio.ensure_future(e.wait()) for e in self.stops]
        try:
            with self.streamer.handed(source, then=resting):
                return await self._watch(plan, start, answers, end, stopped)
        finally:
            self.under_way = None
            end.cancel()
            for s in stopped:
                s.cancel()

    async def _watch(
        self,
        plan: VehiclePlan,
        start: float,
        answers: Callable[[PropHealthChanged], bool],
        end: asyncio.Task[None],
        stopped: Sequence[asyncio.Task[Literal[True]]],
    ) -> FlightOutcome:
        """Until the flight's end, what came first of a trip, a health change, a stop."""
        cmds, rate, n = plan.commands, self.streamer.rate_hz, len(plan.commands)
        while True:
            # what came first is taken first: a trip or a health change before the end
            got = self.health.pending()
            if got is None:
                if any(e.is_set() for e in self.stops):
                    raise FlightStopped
                if end.done():
                    return Flown()
                event = asyncio.ensure_future(self.health.next())
                await asyncio.wait({end, event, *stopped}, return_when=asyncio.FIRST_COMPLETED)
                if not event.done():
                    event.cancel()  # what it would have taken stays queued
                    continue
                got = event.result()
            if isinstance(got, Failsafe):
                cut = min(n, max(0, round((got.t - start) * rate)))
                rest = None
                if cut < n:
                    rest = replace(
                        plan,
                        script=replace(plan.script, t_f=(n - cut) / rate),
                        commands=cmds[cut:],
                    )
                return CutShort(got, rest)
            if answers(got):
                return HealthChanged(got)
            # the health is back to what the plan was made for: the flight goes on


def _holding(t: float) -> tuple[float, ...]:
    """Between flights: every prop at zero."""
    return ZERO
