"""The session in flight, over the link: Level 1's Pilot. It measures the pose from POSE,
plans in the worker process on the vehicle's clock, flies through the Flight, and answers
the health monitor's events: the watchdog's FAILSAFE by re-arming, a prop's health by
Level 2. It also reads every message the vehicle sends, for the view and the records."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable, Sequence
from concurrent.futures import BrokenExecutor, Executor
from dataclasses import replace

import numpy as np

import protocol as p

from ...planning.actuators import PropModel, VehiclePlan
from ...planning.authority import attitude_only, controllability
from ...planning.errors import PlanningError, TooFarForOneScript
from ...planning.feasibility import Verdict, verdict
from ...planning.poses import mean_pose, pose_matrix
from ...planning.prop_specs import VehicleProfile
from ...planning.refine import Stalled
from ...runtime.link import VehicleLink
from ...runtime.streamer import CommandStreamer
from ..records.folder_writes import FolderWrites
from ..records.foxglove_record import FoxgloveRecord
from ..records.outputs import SessionOutputs
from ..records.progress import SessionProgress
from ..records.view import SessionView
from ..spec.config import Session
from ..spec.result import PlanRecord
from .aim import Aim
from .current import StillWaterCurrent
from .errors import SessionAbort
from .faults import FaultInjector
from .flight import CutShort, Flight, FlightStopped, HealthChanged
from .health import Failsafe, HealthMonitor, PropHealthChanged
from .leg_planner import best_leg
from .level1 import LegAsk, Level1
from .level2 import Level2
from .phases import Phase, Phases
from .stuck import HoldAgainst

MAX_WATCHDOG_REARMS = 3  # a fourth trip in one session stops it
CURRENT_SETTLE_TAUS = 3.0  # lag time constants after the props read 0 before drift is measured
# vehicle seconds between looks at the verdict while the vehicle holds still: a run physics
# forbids ends as soon as the water shows it, not at the end of the hold
HOLD_LOOK_S = 0.5


class LinkPilot:
    """Flies the session's maneuvers (`level1`) on `link`. Everything it is handed is open
    and running; it owns none of it."""

    def __init__(
        self,
        *,
        session: Session,
        link: VehicleLink,
        streamer: CommandStreamer,
        pool: Executor,
        phases: Phases,
        outputs: SessionOutputs,
        writes: FolderWrites,
        record: FoxgloveRecord | None,
        view: SessionView,
        say: Callable[..., None],
        profile: VehicleProfile | None = None,
        preload: Sequence[Callable[[], None]] = (),
    ) -> None:
        """`preload`: what the session's end will ask of the planning worker, for it to
        load (import) while the legs fly, where it is idle, one a leg (in lockstep only,
        where a plan waiting behind it changes nothing but wall time)."""
        self.session = session
        self._preload = tuple(preload)
        self.link = link
        self.streamer = streamer
        self.pool = pool
        self.phases = phases
        self.outputs = outputs
        self.writes = writes
        self.record = record
        self.view = view
        self._say = say
        # the props as measured (a profile, or identified by the session) or as declared
        self.profile = profile
        props = (
            PropModel.from_profile(profile)
            if profile is not None
            else PropModel(session.lag, session.delay)
        )
        if session.response is not None:  # [vehicle] response over a profile's own
            props = replace(props, body=session.response)
        self.props = props
        # prop speed to body rate, as the vehicle reports it. A profile's gains already
        # carry command to speed; its Figure-11 lines (command to rate) hold the gains too,
        # and a lag longer than their steady second bends them: they are kept, not used
        self.calibration = link.calibration
        self.health = HealthMonitor()
        flight_settle_s = self.props.settle_s + 2 / session.stream_hz
        self.flight = Flight(
            streamer, link.clock, self.health, (link.closed, writes.failed), flight_settle_s
        )
        self.current = StillWaterCurrent(
            self.props.delay_s + CURRENT_SETTLE_TAUS * self.props.lag_s
        )
        self.aim = Aim(
            self.current,
            session.stream_hz,
            session.pose_ms,
            flight_settle_s,
            streamer.next_deadline,
            self.props.delay_s + self.props.settle_s,
            lambda: None if link.pose is None else link.pose.time_ms / 1000.0,
        )
        # the stamp of the POSE that measures the landing of the flight just flown whole,
        # as the aim counted on it (None: the next measurement is of the next POSEs)
        self._landing_from: float | None = None
        paper_form = any(
            m.script not in ("general", "yaw", "experiment") for m in session.maneuvers
        )
        self.level1 = Level1(session.level1, self.aim, self, paper_form)
        self.level2 = Level2(session.authority, self.say, self.judge, session.level2_fly)
        self.faults = FaultInjector(link, session.faults, self.say)
        self.first_leg = asyncio.Event()  # set when the first leg starts, at t_start
        self.t_start = 0.0  # vehicle time the first leg started (until then: armed)
        self.plans: list[PlanRecord] = []
        self.watchdog_trips: list[float] = []
        self.activity = "starting"
        self._legs = sum(m.legs for m in session.maneuvers)  # in the whole session
        self.maneuver_target: np.ndarray | None = None
        self._cut: VehiclePlan | None = None  # what a watchdog trip left of the last flight
        self._held: HoldAgainst | None = None  # the props held against a stuck one, if any
        self._water_judged = False  # the verdict since the last switch counted the water
        self._lateness_seen = 0  # stream lateness figures already in session.mcap
        # what the props were told and what STATUS said they did, for props_seen
        self.sent: tuple[list[float], list[tuple[int, ...]]] = ([], [])
        self.speeds: tuple[list[float], list[tuple[int, ...]], list[int]] = ([], [], [])
        link.add_wire_listener(self._note_sent)
        link.add_listener(self.on_message)

    # ----------------------------------------------------------------------- the Pilot
    def judge(self, prop_ok: int, what: str, hold: HoldAgainst | None = None) -> Verdict:
        """The feasibility verdict for the props of `prop_ok`: the current as estimated so
        far (with its standard error), seen from the maneuver's target attitude, and the
        push of any failed prop that still spins; with `hold`, the push it leaves, against
        what the props it leaves free reach."""
        estimate = self.current.estimate()
        current, sigma = estimate if estimate is not None else (None, None)
        target = self.maneuver_target
        speeds = self.health.last_speeds
        push = None
        if hold is not None:
            push, prop_ok = np.array(hold.left), prop_ok & ~hold.held_mask()
        elif speeds is not None:
            failed = [speeds[i] if not prop_ok >> i & 1 else 0 for i in range(6)]
            if any(failed):
                push = np.array(self.calibration.twist_from_speeds(failed))
        return verdict(
            prop_ok,
            self.calibration,
            self.props.lag_s,
            current,
            sigma,
            target[:3, :3] if target is not None else None,
            push,
            what,
        )

    def now(self) -> float:
        return self.link.clock.now()

    def armed(self, t: float) -> None:
        """The vehicle armed at vehicle time t: until the first leg starts, the flight's
        time (and the faults') counts from here."""
        self.t_start = t

    def say(self, text: str, level: str = "info") -> None:
        self._say(text, level)

    def attitude_only(self) -> bool:
        return attitude_only(self.level2.authority)

    def target(self, target: np.ndarray, intermediate: bool) -> None:
        if intermediate:
            if self.record is not None:
                self.record.target_point(self.now(), target)
            return
        self.maneuver_target = target
        self.outputs.target(target)
        if self.record is not None:
            self.record.target(self.now(), target)

    def leg_goal(self, goal: np.ndarray) -> None:
        """The goal of the leg about to be flown (telemetry.csv's leg columns)."""
        self.outputs.leg(goal)

    async def measure(self, samples: int = 1) -> tuple[np.ndarray, float]:
        """The first POSE stamped after now or, with `samples` above 1 (a noisy tracking
        system: Level 1's pose_samples), the mean of that many in a row, taken as measured
        at their mean time (exact for a vehicle at rest, or drifting at a steady speed with
        the current). The first measurement after a flight flown whole starts at the POSE
        the aim counted on for its landing (Aim.landing_measured_from), give or take half
        a POSE period, not at whichever comes first after the loop got to it."""
        timeout_s = 5 * self.session.pose_ms / 1000 + 1
        landing_from, self._landing_from = self._landing_from, None
        stamped_from = None
        if landing_from is not None:
            stamped_from = landing_from - 0.5 * self.session.pose_ms / 1000
        poses = await self.link.next_poses(samples, timeout_s, stamped_from)
        return mean_pose(poses), sum(m.time_ms for m in poses) / 1000.0 / len(poses)

    async def measure_landing(self, samples: int) -> tuple[np.ndarray, float, float]:
        """The session's final pose: `samples` POSEs after the last flight and the
        measurement of its landing. Where the vehicle drifts at rest (a current measured, a
        prop stuck spinning), it does not stay where the flight left it: the measurement is
        then referred back along that drift to when the landing was measured, so that the
        final pose is the landing's, measured afresh (not the measurement the landing was
        judged on, which Level 1 picked for being within its tolerance). Returns the pose,
        its time, and how many vehicle seconds it was referred back (0: not referred)."""
        here, mean_t = await self.measure(samples)
        landing_t = self.aim.pose_t  # the last measurement, after the last flight
        drift = self.aim.resting_drift(here)
        back = mean_t - landing_t
        if landing_t <= 0 or back <= 0 or not drift.any():
            return here, mean_t, 0.0
        referred = here.copy()
        referred[:3, 3] -= drift * back
        return referred, landing_t, back

    async def hold_still(self, seconds: float) -> None:
        """The props stay at rest (the stream's resting source) for `seconds` of vehicle
        time while the POSEs feed the current's estimate; then the verdict is made again
        with the water measured, if it was not. Meanwhile, every HOLD_LOOK_S, a verdict the
        water already forbids (beyond its uncertainty: the verdict's own margin) ends the
        run there: a stuck prop in strong water ended 5.3 s after its switch, 0.3 s past
        the issue's 5 s, at the end of a 2 s hold whose first half had said so."""
        looks = max(1, math.ceil(seconds / HOLD_LOOK_S - 1e-9))
        for look in range(1, looks + 1):
            await self.link.clock.sleep(seconds / looks)
            self._judge_with_the_water(whole_hold=look == looks)

    def _judge_with_the_water(self, whole_hold: bool) -> None:
        """A verdict made before any still spell (at the start, or at a switch whose water
        is measured afresh) counted no current: once one has measured it, the verdict is
        made again, once a switch, and a run physics forbids ends here (Infeasible). Before
        the hold is whole, only a verdict that forbids the run is made: one that allows it
        waits for the whole hold's estimate."""
        level2 = self.level2
        if self._water_judged or self.current.estimate() is None:
            return
        self._water_judged = whole_hold
        level2.judge_health(
            level2.planned_ok, "with the water measured", level2.hold, keep=whole_hold
        )

    async def plan(self, ask: LegAsk) -> VehiclePlan:
        """A plan for the leg, in the worker process while the stream goes on; in lockstep it
        costs a fixed plan_s of vehicle time, whatever the machine. After a watchdog trip on
        an authority that cannot be planned for from anywhere (the tank experiment's roll and
        pitch pairs reach rotations only), the cut script goes on from where it was cut."""
        self.phases.go(Phase.PLANNING, self.now())
        auth = self.level2.authority
        cut, self._cut = self._cut, None
        if cut is not None and not controllability(auth).controllable:
            self.say(
                f"{auth} cannot be planned for from the measured pose: {cut.script.name} goes "
                "on from where the watchdog cut it"
            )
            return cut
        hold = self.level2.hold
        request = ask.request(
            auth,
            self.props if hold is None else replace(self.props, push=hold.left),
            self.session.stream_hz,
            self.calibration,
            self.session.compensate,
            self.level2.cycles,
        )
        try:
            work = asyncio.get_running_loop().run_in_executor(self.pool, best_leg, request)
            vp = await self.link.clock.compute(work)
        except (TooFarForOneScript, Stalled):
            raise  # Level 1's to decide: a flight aimed again may ask too much
        except PlanningError as err:
            raise SessionAbort(f"planning failed: {err}") from err
        except BrokenExecutor as err:
            raise SessionAbort(
                "the planning worker process died (killed, or out of memory) while it planned"
            ) from err
        if self._preload and self.link.engaged:  # one a leg, while it flies (__init__)
            with contextlib.suppress(BrokenExecutor, RuntimeError):  # the end will say
                self.pool.submit(self._preload[0])
            self._preload = self._preload[1:]
        self.plans.append(
            PlanRecord(
                round(self.now(), 3),
                vp.script.name,
                list(auth.names),
                vp.script.t_f,
                [float(v) for v in ask.candidates[vp.candidate][1]],  # what it was aimed at
                [float(v) for v in vp.predicted_gamma],
                vp.predicted_error,
                self.aim.current_mm_s(),
            )
        )
        return vp

    async def fly(self, plan: VehiclePlan, what: str, start_at: float) -> bool:
        """Stream one plan; True when it ran to the end, False when it was cut short (the
        watchdog, Level 2) and the leg is to be planned again. The session is back to
        planning (measuring the pose) when it returns."""
        flown = await self._fly(plan, what, start_at)
        self.phases.go(Phase.PLANNING, self.now())
        return flown

    async def _fly(self, plan: VehiclePlan, what: str, start_at: float) -> bool:
        self.check_the_folder()
        # what the vehicle said while this was planned, answered before it flies: a trip
        # (props at 0) by re-arming, then a change of the props' health by Level 2
        trip = self.health.take_trip()
        if trip is not None:
            await self._rearm(trip)
        change = self.health.take_change()
        if change is not None and self.level2.answers(change):
            await self._switch(change)
            return False
        start = self.flight.start_after(start_at)
        if not self.first_leg.is_set():
            self.t_start = start
            self.first_leg.set()
        self.phases.go(Phase.FLYING, start)
        self.activity = f"{what}: {plan.script.name}"
        cmds = plan.commands
        self._say(
            f"{what}: {plan.script.name} on {self.level2.authority}, {plan.script.t_f:.1f} s, "
            f"commands {int(cmds.min())}..{int(cmds.max())}, predicted miss "
            f"{plan.predicted_error:.2e}",
            when=start,
        )
        self.current.commanding(start, start + plan.script.t_f)
        self._landing_from = None
        try:
            outcome = await self.flight.fly(plan, start, self.level2.answers)
        except FlightStopped:
            if self.link.error is not None:
                raise SessionAbort(f"link lost: {self.link.error}") from None
            self.check_the_folder()
            raise
        self.check_the_folder()
        if isinstance(outcome, CutShort):
            if outcome.rest is None:  # tripped while the props spun down: flown whole
                await self._rearm(outcome.trip, "the script had been flown whole")
                return True
            await self._rearm(outcome.trip)
            self._cut = outcome.rest
            return False
        if isinstance(outcome, HealthChanged):
            await self._switch(outcome.change)
            return False
        self._landing_from = self.aim.landing_measured_from(start, plan.script.t_f)
        return True

    # ----------------------------------------------------------------------- answers
    def begin_maneuver(self) -> None:
        """A new maneuver: what a watchdog trip cut of the last one is not resumed."""
        self.check_the_folder()
        self._cut = None

    def check_the_folder(self) -> None:
        """A folder that stopped taking the record stops the session."""
        if self.writes.error is not None:
            raise SessionAbort(f"{self.writes.error} (in {self.outputs.folder})")

    async def _rearm(
        self, trip: Failsafe, then: str = "planning again from the measured pose"
    ) -> None:
        """The vehicle's watchdog tripped: the stream stalled past watchdog_ms (a loaded
        machine at a high time scale, say) and the vehicle went to FAILSAFE with its props
        stopped. ARM again, as an operator would, let the props spin down, and go on."""
        self.phases.go(Phase.REARMING, self.now())
        watchdog = self.link.info.watchdog_ms if self.link.info else "?"
        if len(self.watchdog_trips) >= MAX_WATCHDOG_REARMS:
            raise SessionAbort(
                f"the vehicle's watchdog tripped {len(self.watchdog_trips) + 1} times "
                f"(FAILSAFE at t={trip.t:.2f} s): the command stream keeps stalling "
                f"past {watchdog} ms; session stopped"
            )
        self.watchdog_trips.append(trip.t)
        self._say(
            f"the vehicle's watchdog tripped (no command for {watchdog} ms): re-arming, and {then}",
            "warning",
            when=trip.t,
        )
        await self.link.arm()
        self.health.rearmed(self.now())
        await self.link.clock.sleep(self.props.settle_s)

    async def _switch(self, change: PropHealthChanged) -> None:
        """Level 2: every command zeroed (the flight holds them), the authority derived from
        the props' health; the props spin down before the vehicle is measured again."""
        self.phases.go(Phase.SWITCHING, self.now())
        t = self.now()
        await self.level2.switch(
            change,
            self.health,
            t,
            lambda: self.link.clock.sleep(self.props.settle_s),
            self.calibration,
            self.faults.injected_before(t),
        )
        self._hold_against(self.level2.hold)
        self._water_judged = self.current.estimate() is not None
        if self.level2.cycles:
            self.level1.flying_cycles()

    def _hold_against(self, hold: HoldAgainst | None) -> None:
        """From a switch on, the props Level 2 holds against a stuck one spin at their
        partners' speed whenever no plan asks otherwise, and a still spell for the current's
        estimate is one at those speeds; the drift changed, so it is measured again."""
        if hold == self._held:  # the same props held as before: the same drift at rest
            return
        self._held = hold
        if hold is None:
            self.flight.hold_at(None)
            self.current.restart((0,) * 6)
            return
        speeds = np.array(hold.speeds())
        if self.props.props is not None:  # each prop's own curve: the command for that speed
            specs = zip(self.props.props, speeds, strict=True)
            speeds = np.array([float(spec.command_for(v)) for spec, v in specs])
        self.flight.hold_at(tuple(float(v) for v in speeds))
        self.current.restart(hold.resting(), np.array(hold.left[3:]))

    # ----------------------------------------------------------------------- what it hears
    def progress(self) -> SessionProgress:
        return SessionProgress(
            self.level2.authority,
            maneuvers=len(self.session.maneuvers),
            maneuver_index=self.level1.maneuver_index,
            activity=self.activity,
            legs=self._legs,
            legs_done=self.level1.legs_done,
            flight=self.flight.under_way,
            target=self.maneuver_target,
            prop_ok=self.health.prop_ok,
        )

    def _note_sent(
        self, direction: str, seq: int, msg: p.Message | p.Undecodable, vt: float, raw: bytes
    ) -> None:
        if direction == "tx" and isinstance(msg, p.MotorCmd):
            self.sent[0].append(vt)
            self.sent[1].append(msg.commands)

    def on_message(self, msg: p.Message, vt: float) -> None:
        if isinstance(msg, p.Status):
            t = msg.time_ms / 1000.0
            self.speeds[0].append(t)
            self.speeds[1].append(msg.prop_speeds)
            self.speeds[2].append(msg.prop_ok)
            self.health.status(msg)
            self.current.status(t, msg.prop_speeds)
            counters = self.link.counters()
            self.view.status(msg, counters, self.progress(), self.streamer.last_command)
            if self.record is not None:
                lateness = self.streamer.lateness
                self.record.link(vt, counters, lateness[self._lateness_seen :])
                self._lateness_seen = len(lateness)
        elif isinstance(msg, p.Pose):
            attitude = pose_matrix(msg)[:3, :3] if self.current.push is not None else None
            self.current.pose(msg.time_ms / 1000.0, np.array(msg.position_m), attitude)
            progress = self.progress()
            self.outputs.pose(msg, progress, self.streamer.last_command)
            self.view.pose(msg, progress)
