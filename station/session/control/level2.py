"""Level 2: when a prop's health changes, the authority the healthy props leave, checked for
controllability and taken, so that the next plan is made for it. No link in it: it reads a
HealthMonitor and waits on the vehicle's clock through `settle`."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import replace

from protocol import ALL_PROPS_OK
from protocol.vehicle import N_PROPS, Calibration

from ...planning.authority import Authority, controllability
from ...planning.feasibility import Verdict
from ..spec.result import Switch
from .authority_left import authority_left
from .errors import Infeasible, SessionAbort
from .health import HealthMonitor, PropHealthChanged, failed_and_recovered
from .stuck import stuck_push

Say = Callable[[str, str], None]
#: the feasibility verdict for a health (STATUS's prop_ok), naming the change it is for
Judge = Callable[[int, str], Verdict]


def health_change_text(before: int, ok: int) -> str:
    """'prop 5 failed, prop 2 recovered'."""
    failed, back = failed_and_recovered(before, ok)
    return ", ".join([f"prop {i} failed" for i in failed] + [f"prop {i} recovered" for i in back])


class Level2:
    """The session's authority (`declared`: a name, a list, or `props`) as the props' health
    leaves it, or with `fly` "fastest" what the props left push. `authority` and
    `planned_ok` are what the next plan is made for."""

    def __init__(
        self, declared: str, say: Say, judge: Judge | None = None, fly: str = "declared"
    ) -> None:
        self.declared = declared
        self.fly = fly  # [level2] fly: "declared", or "fastest" (what the props left push)
        self.say = say
        self.judge = judge
        self.verdict: Verdict | None = None  # the last one: before the flight, or a switch's
        self.authority: Authority = authority_left(declared)
        self.planned_ok = ALL_PROPS_OK
        self.switches: list[Switch] = []

    def answers(self, change: PropHealthChanged) -> bool:
        """The change leaves the props' health other than the plans are made for: a switch."""
        return change.new != self.planned_ok

    async def switch(
        self,
        change: PropHealthChanged,
        health: HealthMonitor,
        now: float,
        settle: Callable[[], Awaitable[None]],
        calibration: Calibration,
        fault_time_s: float | None = None,
    ) -> Switch:
        """Take the authority for the props' health after `change` (the props are held at
        zero by the caller), let the props spin down (`settle`), and take each further change
        meanwhile (the second prop of a pair, say) into the same switch. Raises SessionAbort
        when what is left is not controllable, or a failed prop still spins."""
        before, old = self.planned_ok, self.authority
        self.switches.append(Switch(now, "", str(old), "", fault_time_s))
        ok = change.new
        self._adopt(before, ok, old)
        await settle()
        while (later := health.take_change()) is not None:
            ok = later.new
            self._adopt(before, ok, old)
            await settle()
        self.judge_health(ok, f"after {health_change_text(before, ok)}")
        self._refuse_a_stuck_prop(health, ok, calibration)
        return self.switches[-1]

    def judge_health(self, ok: int, what: str) -> None:
        """The feasibility verdict for health `ok` (before the flight, at a switch), kept;
        raises Infeasible when physics forbids the rest of the run (said in one line)."""
        if self.judge is None:
            return
        verdict = self.judge(ok, what)
        self.verdict = verdict
        if not verdict.feasible:
            assert verdict.reason is not None
            self.say(f"infeasible: {verdict.reason}", "error")
            raise Infeasible(verdict.reason, verdict.summary())

    def _adopt(self, before: int, ok: int, old: Authority) -> None:
        """The authority for prop health `ok`, checked and taken; the switch says why. The
        session's declared authority, as the props left leave it; where that is no longer
        controllable but what the props left push is (a declared Example (a) losing its
        pitch pair keeps {A1, A3}, while the roll and yaw pairs still push {A1, A3, A5,
        A6}), the props' own: physics allows the run, and the general planner flies it."""
        new = authority_left(self.declared, ok)
        reason = health_change_text(before, ok)
        c = controllability(new)
        if self.fly == "fastest" and self.declared != "props":  # what the props left push
            new = authority_left("props", ok)
            c = controllability(new)
        elif not c.controllable and self.declared != "props":
            own = authority_left("props", ok)
            if controllability(own).controllable:
                self.say(
                    f"Level 2: the session's authority {new} is not controllable after "
                    f"{reason}; flying what the props left push, {own}",
                    "warning",
                )
                new, c = own, controllability(own)
        self.switches[-1] = replace(self.switches[-1], reason=reason, new=str(new))
        self.say(f"Level 2: {reason}: all commands zeroed; authority {old} -> {new}", "warning")
        if not c.controllable:
            self.judge_health(ok, f"after {reason}")  # physics, when the props left cannot either
            raise SessionAbort(
                f"after {reason} the authority {new} is not controllable (never reaches "
                f"{', '.join(c.unreachable)}): session stopped"
            )
        self.authority = new
        self.planned_ok = ok

    @property
    def cycles(self) -> bool:
        """Legs are flown as bracket cycles where they need a direction the props left push
        only through a bracket: [level2] fly = "fastest", after a switch."""
        return self.fly == "fastest" and self.planned_ok != ALL_PROPS_OK

    def _refuse_a_stuck_prop(
        self, health: HealthMonitor, ok: int, calibration: Calibration
    ) -> None:
        """Once the healthy props have spun down, a failed prop that still spins is a push
        no drift-free script can be planned around: stop, and say what it pushes."""
        failed = [i + 1 for i in range(N_PROPS) if not ok >> i & 1]
        speeds = health.last_speeds
        push = None if speeds is None else stuck_push(speeds, failed, calibration)
        if push is not None:
            raise SessionAbort(
                f"{push}, which no motion script of {self.authority} can be planned "
                "around (the planner's scripts assume no drift): session stopped"
            )
