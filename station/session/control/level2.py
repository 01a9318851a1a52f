"""Level 2: when a prop's health changes, the authority the healthy props leave, checked for
controllability and taken, so that the next plan is made for it. No link in it: it reads a
HealthMonitor and waits on the vehicle's clock through `settle`."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import replace

from protocol import ALL_PROPS_OK
from protocol.vehicle import Calibration

from ...planning.authority import Authority, Controllability, controllability
from ...planning.feasibility import Verdict
from ..spec.result import Switch
from .authority_left import authority_left
from .errors import Infeasible, SessionAbort
from .health import HealthMonitor, PropHealthChanged, failed_and_recovered
from .stuck import HoldAgainst, hold_against

Say = Callable[[str, str], None]
#: the feasibility verdict for a health (STATUS's prop_ok), naming the change it is for,
#: with the props held against a stuck one, if any
Judge = Callable[[int, str, HoldAgainst | None], Verdict]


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
        #: the props held against failed ones that still spin (stuck.py), since the last switch
        self.hold: HoldAgainst | None = None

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
        when what is left is not controllable, or a failed prop spins in a way the props
        left cannot hold against; with one they can, `hold` says how (stuck.py)."""
        before, old = self.planned_ok, self.authority
        self.switches.append(Switch(now, "", str(old), "", fault_time_s))
        ok = change.new
        self._adopt(before, ok, old)
        await settle()
        while (later := health.take_change()) is not None:
            ok = later.new
            self._adopt(before, ok, old)
            await settle()
        speeds = health.last_speeds
        hold = None if speeds is None else hold_against(speeds, ok, calibration)
        what = f"after {health_change_text(before, ok)}"
        if isinstance(hold, HoldAgainst):
            self._hold(hold, before, ok)
            self.judge_health(ok, what, hold)
        else:
            self.hold = None
            self.judge_health(ok, what)
            if hold is not None:  # a failed pair spinning apart: a rotation nothing cancels
                raise SessionAbort(f"{hold}: session stopped")
        return self.switches[-1]

    def judge_health(
        self, ok: int, what: str, hold: HoldAgainst | None = None, keep: bool = True
    ) -> None:
        """The feasibility verdict for health `ok` (before the flight, at a switch), kept;
        raises Infeasible when physics forbids the rest of the run (said in one line). With
        `keep` False, a look: a verdict that allows the run is not kept (one made later on
        more of the water will be)."""
        if self.judge is None:
            return
        verdict = self.judge(ok, what, hold)
        if verdict.feasible and not keep:
            return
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
        reason = health_change_text(before, ok)
        new, c = self._authority_for(ok, reason)
        self.switches[-1] = replace(self.switches[-1], reason=reason, new=str(new))
        # a prop held against a stuck one stays at its speed through a later switch
        rest = "all commands zeroed" if self.hold is None else "every command at rest"
        self.say(f"Level 2: {reason}: {rest}; authority {old} -> {new}", "warning")
        if not c.controllable:
            self.judge_health(ok, f"after {reason}")  # physics, when the props left cannot either
            raise SessionAbort(
                f"after {reason} the authority {new} is not controllable (never reaches "
                f"{', '.join(c.unreachable)}): session stopped"
            )
        self.authority = new
        self.planned_ok = ok

    def _authority_for(self, ok: int, reason: str) -> tuple[Authority, Controllability]:
        """The authority to fly with the props of `ok` free: the session's declared one, as
        they leave it, or what they push (fly "fastest", or where the declared one is no
        longer controllable but theirs is)."""
        new = authority_left(self.declared, ok)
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
        return new, c

    def _hold(self, hold: HoldAgainst, before: int, ok: int) -> None:
        """Hold against a stuck prop: its partner is busy, so the authority is what the other
        props push; the push left is flown against as a drift."""
        reason = health_change_text(before, ok)
        new, c = self._authority_for(ok & ~hold.held_mask(), reason)
        self.say(f"Level 2: {hold.line()}; authority {self.authority} -> {new}", "warning")
        self.switches[-1] = replace(self.switches[-1], new=str(new))
        if not c.controllable:
            self.judge_health(ok, f"after {reason}", hold)
            raise SessionAbort(
                f"{hold.line()}: the props left free, {new}, are not controllable (never "
                f"reaches {', '.join(c.unreachable)}): session stopped"
            )
        self.authority = new
        self.hold = hold

    @property
    def cycles(self) -> bool:
        """Legs are flown as bracket cycles where they need a direction the props left push
        only through a bracket: [level2] fly = "fastest", after a switch."""
        return self.fly == "fastest" and self.planned_ok != ALL_PROPS_OK
