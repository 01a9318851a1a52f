"""The session file's faults, injected at their times as SIM_FAULT, counted from the start of
the first leg (vehicle time). Whether the vehicle is a simulator is what its HELLO_ACK says
(flags bit 0, docs/protocol.md), not whether the station started it: on one that is not,
each fault is skipped and said."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import protocol as p

from ...runtime.link import VehicleLink
from ..spec.config import Fault
from ..spec.result import FaultNotInjected, FaultRecord

Say = Callable[[str, str], None]


class FaultInjector:
    def __init__(self, link: VehicleLink, faults: tuple[Fault, ...], say: Say) -> None:
        self.link = link
        self.faults = sorted(faults, key=lambda f: f.at)
        self.say = say
        self.injected: list[FaultRecord] = []  # each prop's, when it was sent
        self.not_injected: list[FaultNotInjected] = []
        self._tried = 0  # faults of the file injected (or begun) or skipped, in time order

    def injected_before(self, t: float) -> float | None:
        """The vehicle time of the last fault injected at or before t, if any."""
        return max((f.t for f in self.injected if f.t <= t), default=None)

    async def run(
        self, first_leg: asyncio.Event, t_start: Callable[[], float], simulator: bool
    ) -> None:
        """Inject each fault at its time after the first leg starts (`first_leg` is set
        then, and `t_start` gives its vehicle time); cancelled when the maneuvers end.
        `simulator`: the vehicle's HELLO_ACK announces one (it takes SIM_FAULT)."""
        await first_leg.wait()
        started = t_start()
        clock = self.link.clock
        for fault in self.faults:
            await clock.sleep_until(started + fault.at)
            self._tried += 1
            if not simulator:
                self.say(f"fault at {fault.at:g} s skipped: the vehicle is not a simulator", "info")
                self.not_injected.append(
                    FaultNotInjected(fault.at, list(fault.props), "not a simulator")
                )
                continue
            for prop in fault.props:
                t = clock.now()
                self.say(f"injecting {fault.kind.name} on prop {prop}", "warning")
                await self.link.expect_ok(p.SimFault(prop, fault.kind, fault.value))
                self.injected.append(FaultRecord(t, prop, fault.kind.name))

    def note_the_rest(self, ended: float) -> None:
        """A fault whose time came after the last maneuver ended (`ended` vehicle seconds
        after the first leg began) was never injected: said, and in the summary, so that a
        session that passes does not pass for a fault it never saw."""
        for fault in self.faults[self._tried :]:
            self.say(
                f"fault at {fault.at:g} s on prop(s) {', '.join(map(str, fault.props))} not "
                f"injected: the maneuvers ended {ended:.2f} s after the first leg began",
                "warning",
            )
            self.not_injected.append(
                FaultNotInjected(fault.at, list(fault.props), f"ended at {ended:.2f} s")
            )
