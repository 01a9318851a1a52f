"""Lockstep on the station's side: an asyncio event loop whose clock is the vehicle's.

Once a link engages lockstep, `LockstepLoop.time()` is the vehicle's time and moves only
when the vehicle says it has run: whenever the station has nothing left to do now (the loop
would block in select), the loop grants the vehicle time up to the station's next timer,
waits for its SIM_CLOCK, and goes on from the time it reached. Every asyncio timer (sleep,
wait_for, call_later) then runs on vehicle time, with no second code path: the streamer,
the link's timeouts, Level 1 and Level 2 are the same code in real time and in lockstep.

Work that takes wall time outside the loop (a plan computed in a worker process) is
`hold`: vehicle time may run up to the hold's time while the work goes on, and then stands
still until it is done, so what the station sees never depends on how fast the machine is.
"""

from __future__ import annotations

import asyncio
import heapq
import selectors
import time
from collections.abc import Callable, Mapping
from concurrent.futures import Future as ConcurrentFuture
from dataclasses import dataclass
from typing import Any

import protocol as p

IDLE_GRANT_S = 1.0  # vehicle seconds granted when the station has no timer at all
REPLY_POLL_S = 0.05  # wall seconds between checks while the vehicle runs a grant
HOLD_POLL_S = 0.05  # wall seconds between checks while time stands still for held work
GRANT_TIMEOUT_S = 10.0  # wall seconds a vehicle may take to answer a grant before it is lost


class Stepper:
    """One engaged vehicle's clock, as the station grants it: what was granted, what the
    vehicle reached, and the holds that keep time from passing work not yet done."""

    def __init__(
        self,
        loop: LockstepLoop,
        write: Callable[[bytes], None],
        fail: Callable[[p.LinkError], None],
    ) -> None:
        self.loop = loop
        self._write = write
        self._fail = fail
        self.awaiting: int | None = None  # the time granted (us) while the vehicle runs
        self._granted_wall = 0.0
        self._holds: list[tuple[float, int, asyncio.Future[Any] | ConcurrentFuture[Any]]] = []
        self._hold_count = 0
        self.grants = 0
        self.unasked = 0  # SIM_CLOCKs with no grant out, counted and left aside
        self.wall_waiting_s = 0.0  # wall seconds spent waiting for the vehicle's answers
        self.wall_held_s = 0.0  # ... and for held work (planning)
        self._wall_engaged = time.monotonic()
        self.wall_engaged_s = 0.0  # wall seconds from engaging to letting go

    def hold(self, until: float, work: asyncio.Future[Any] | ConcurrentFuture[Any]) -> None:
        """Vehicle time may not pass `until` (loop time) before `work` is done."""
        self._hold_count += 1
        heapq.heappush(self._holds, (until, self._hold_count, work))

    def _next_hold(self) -> float | None:
        holds = self._holds
        while holds and holds[0][2].done():
            heapq.heappop(holds)
        return holds[0][0] if holds else None

    def select(
        self, inner: selectors.BaseSelector, timeout: float | None
    ) -> list[tuple[selectors.SelectorKey, int]]:
        """The loop's select: what is ready now; or, with the station idle, a grant up to
        its next timer (or hold) and what the vehicle answers."""
        events = inner.select(0)
        if events or timeout == 0:
            return events
        if self.awaiting is None:
            now = self.loop.time()
            target = now + (IDLE_GRANT_S if timeout is None else timeout)
            hold = self._next_hold()
            if hold is not None and hold <= target:
                if hold <= now:  # time stands still until the held work is done
                    started = time.monotonic()
                    events = inner.select(HOLD_POLL_S)
                    self.wall_held_s += time.monotonic() - started
                    return events
                target = hold
            self._grant(max(p.microseconds(now) + 1, p.microseconds(target)))
        return self._wait(inner)

    def _grant(self, until_us: int) -> None:
        self.awaiting = until_us
        self._granted_wall = time.monotonic()
        self.grants += 1
        self._write(p.SimStep(until_us).to_frame(0))  # out of band: no SEQ number

    def _wait(self, inner: selectors.BaseSelector) -> list[tuple[selectors.SelectorKey, int]]:
        started = time.monotonic()
        events = inner.select(REPLY_POLL_S)
        now = time.monotonic()
        self.wall_waiting_s += now - started
        if not events and now - self._granted_wall > GRANT_TIMEOUT_S:
            granted, self.awaiting = self.awaiting, None
            self._fail(
                p.LinkTimeoutError(
                    f"vehicle stopped answering lockstep grants: none in {GRANT_TIMEOUT_S:g} s "
                    f"of wall time (granted up to t={(granted or 0) / 1e6:.3f} s)"
                )
            )
        return events

    def reached(self, clock: p.SimClock) -> None:
        """The vehicle's SIM_CLOCK: its clock stands at clock.time_us; so does the loop's."""
        granted, self.awaiting = self.awaiting, None
        if clock.result is not p.Result.OK:
            self._fail(
                p.LinkError(
                    f"vehicle would not honour the grant to t="
                    f"{(granted or 0) / 1e6:.6f} s: it answered {clock.result.name} "
                    f"with its clock at t={clock.time_s:.6f} s"
                )
            )
            return
        if granted is None:  # unasked: the clock is where the last answer said
            self.unasked += 1
            return
        if not self.loop.time() <= clock.time_s <= granted / 1e6:
            self._fail(
                p.LinkError(
                    f"vehicle's clock went to t={clock.time_s:.6f} s on a grant from "
                    f"t={self.loop.time():.6f} s to t={granted / 1e6:.6f} s"
                )
            )
            return
        self.loop.advance_to(clock.time_s)

    def let_go(self) -> None:
        self.wall_engaged_s = time.monotonic() - self._wall_engaged

    def stats(self) -> LockstepStats:
        return LockstepStats(
            grants=self.grants,
            unasked_answers=self.unasked,
            wall_engaged_s=round(self.wall_engaged_s, 3),
            wall_waiting_for_vehicle_s=round(self.wall_waiting_s, 3),
            wall_held_for_planning_s=round(self.wall_held_s, 3),
        )


@dataclass(frozen=True, slots=True)
class LockstepStats:
    """How the vehicle was granted its time while a link was engaged: the grants, the
    SIM_CLOCKs nobody asked for, and where the wall time went."""

    grants: int
    unasked_answers: int
    wall_engaged_s: float
    wall_waiting_for_vehicle_s: float
    wall_held_for_planning_s: float


class _Selector(selectors.BaseSelector):
    """The loop's selector: the system's own, and the stepper's grants when engaged."""

    def __init__(self, loop: LockstepLoop) -> None:
        self._inner = selectors.DefaultSelector()
        self._loop = loop

    def register(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._inner.register(fileobj, events, data)

    def unregister(self, fileobj: Any) -> selectors.SelectorKey:
        return self._inner.unregister(fileobj)

    def modify(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._inner.modify(fileobj, events, data)

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        stepper = self._loop.stepper
        if stepper is None:
            return self._inner.select(timeout)
        return stepper.select(self._inner, timeout)

    def get_map(self) -> Mapping[Any, selectors.SelectorKey]:
        return self._inner.get_map()

    def close(self) -> None:
        self._inner.close()


class LockstepLoop(asyncio.SelectorEventLoop):
    """A selector event loop on the wall clock, or on an engaged vehicle's clock."""

    def __init__(self) -> None:
        self.stepper: Stepper | None = None
        self._virtual: float | None = None
        # once let go: the vehicle time it stood at, and the wall clock's then
        self._let_go_at: tuple[float, float] | None = None
        super().__init__(_Selector(self))

    def time(self) -> float:
        return time.monotonic() if self._virtual is None else self._virtual

    def vehicle_time(self) -> float:
        """The vehicle's time: the loop's while engaged; once let go (a link that failed),
        the time it stood at and the wall seconds since, so that what is said after a link
        failure is still timed on the session's one time base."""
        if self._virtual is not None:
            return self._virtual
        if self._let_go_at is not None:
            vehicle_t, wall = self._let_go_at
            return vehicle_t + time.monotonic() - wall
        return time.monotonic()

    @property
    def virtual(self) -> bool:
        return self._virtual is not None

    def engage(self, stepper: Stepper, vehicle_t: float) -> None:
        """From now on the loop's time is the vehicle's, starting at vehicle_t."""
        self._let_go_at = None
        self._rebase(vehicle_t)
        self.stepper = stepper

    def disengage(self) -> None:
        """Back to the wall clock: the timers still pending fall due as far ahead of now."""
        self.stepper = None
        if self._virtual is not None:
            self._let_go_at = (self._virtual, time.monotonic())
            self._rebase(None)

    def advance_to(self, vehicle_t: float) -> None:
        assert self._virtual is not None and vehicle_t >= self._virtual
        self._virtual = vehicle_t

    def _rebase(self, vehicle_t: float | None) -> None:
        """Move to another clock; each pending timer keeps its distance from now (the heap
        of timers keeps its order under a common shift). The one place that reads CPython's
        BaseEventLoop internals: its heap of timers, `_scheduled`, and each one's `_when`."""
        old = self.time()
        self._virtual = vehicle_t
        shift = self.time() - old
        for handle in self._scheduled:  # type: ignore[attr-defined]
            handle._when += shift


def lockstep_loop_factory() -> asyncio.AbstractEventLoop:
    return LockstepLoop()


def running_lockstep_loop() -> LockstepLoop | None:
    loop = asyncio.get_running_loop()
    return loop if isinstance(loop, LockstepLoop) else None
