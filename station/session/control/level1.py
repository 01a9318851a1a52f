"""Level 1: intermittent pose feedback. A maneuver is flown as legs to intermediate target
points, each planned from the pose measured at its start; at the maneuver's end,
corrections until the vehicle is within tolerance. No link in it: it measures, plans and
flies through a Pilot, which the session runner is (and a test may be)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from protocol.vehicle import Calibration

from ...planning import se3
from ...planning.actuators import PropModel, VehiclePlan
from ...planning.authority import Authority
from ...planning.cycle_script import cycles_fly
from ...planning.errors import TooFarForOneScript
from ...planning.planner import leg_target
from ...planning.poses import errors, relative_gamma, target_matrix
from ...planning.refine import Stalled
from ..spec.config import MAX_POSE_SAMPLES, Level1Settings, Maneuver
from ..spec.result import Level1Stop
from .aim import Aim
from .errors import SessionAbort
from .leg_planner import LegRequest, preferred_script

# of the Level 1 tolerance: the shortest correction predicted to land this close is taken
GOOD_ENOUGH_SHARE = 0.2
#: vehicle seconds a correction flown as bracket cycles is asked to take, at most (one
#: cycle at the verdict's reach: the cycles script lengthens it where the target asks
#: more); a session's correction_tf is sized for the paper's slow scripts (60 s for script
#: (10)), over which a current's drift outgrows what the aim knows of it
CYCLES_CORRECTION_TF = 12.0
# the durations tried for a correction, as shares of [level1] correction_tf
CORRECTION_DURATIONS = (1.0, 1.25, 1.5, 0.8)
# vehicle seconds Level 1 holds still, props at zero, at most, before a flight it aims, for
# the current to be known well enough to aim it (in steps of CURRENT_HOLD_STEP_S)
MAX_CURRENT_HOLD_S = 10.0
CURRENT_HOLD_STEP_S = 2.0
# times a leg Newton cannot plan is split, the rest of its maneuver one more leg each time
MAX_LEG_SPLITS = 3
# times a flight stretched past every duration it was aimed for is aimed again
MAX_REAIMS = 4
# corrections in a row, each landing as far from its predicted landing as it was from the
# target, after which Level 1 stops: its corrections are making it no better
DIVERGED_CORRECTIONS = 2


@dataclass(frozen=True, slots=True)
class LegAsk:
    """A leg Level 1 wants planned: the pilot adds the authority, the props and the link's
    calibration. `paper_form`: the pilot may fly the paper's own script for the authority
    (Example (a) -> (9), Example (b) -> (10)) instead of the general one."""

    candidates: tuple[tuple[float, tuple[float, ...]], ...]  # (t_f, relative target)
    script: str
    eps: float | None
    periods: float | None
    refined: bool
    good_enough: float = 0.0
    paper_form: bool = False

    def request(
        self,
        authority: Authority,
        props: PropModel,
        rate_hz: float,
        calibration: Calibration,
        compensate: bool,
        cycles: bool = False,
    ) -> LegRequest:
        """The leg for the worker process, on `authority` through `props`: a general leg
        flies bracket cycles where `cycles` allows and the authority reaches each axis it
        lacks through a single bracket; else, in a paper-form session, the paper's script
        for the authority, with its own eps and M."""
        script, eps, periods = self.script, self.eps, self.periods
        if script == "general" and cycles and cycles_fly(authority):
            script = "cycles"
        elif script == "general" and self.paper_form:
            script = preferred_script(authority)
            eps, periods = None, None
        return LegRequest(
            candidates=self.candidates,
            script=script,
            authority=authority,
            props=props,
            rate_hz=rate_hz,
            calibration=calibration,
            compensate=compensate,
            eps=eps,
            periods=periods,
            refined=self.refined,
            good_enough=self.good_enough,
        )


class Pilot(Protocol):
    """What Level 1 needs of a session, all on the vehicle's clock."""

    def now(self) -> float: ...

    async def measure(self, samples: int = 1) -> tuple[np.ndarray, float]:
        """The vehicle's pose (a 4x4 world pose), the mean of `samples` POSEs in a row, and
        the vehicle time it was measured at (their mean)."""
        ...

    async def plan(self, ask: LegAsk) -> VehiclePlan: ...

    async def fly(self, plan: VehiclePlan, what: str, start_at: float) -> bool:
        """True when the plan was flown to its end (False: cut short, to be planned again)."""
        ...

    async def hold_still(self, seconds: float) -> None:
        """The props at rest (at zero, or a prop held against a stuck one at its speed)
        for `seconds` of vehicle time: a still spell, over which the water current is
        measured (and the feasibility verdict made again with it, if it was not)."""
        ...

    def target(self, target: np.ndarray, intermediate: bool) -> None:
        """The maneuver's target (or an intermediate target point) from now on."""
        ...

    def leg_goal(self, goal: np.ndarray) -> None:
        """The goal of the leg about to be flown."""
        ...

    def say(self, text: str, level: str = "info") -> None: ...

    def attitude_only(self) -> bool:
        """The authority now pushes rotations only, though it reaches every attitude (the
        tank experiment's roll and pitch pairs): Level 1 corrects the attitude alone."""
        ...


def _floats(values: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def aimed_again(lengths: list[tuple[float, float]]) -> float:
    """Where to aim a flight next, from the (aimed for, came back) lengths of its plans so
    far: the length at which the plan would come back as long as it was aimed for. With
    one plan, its own length (bracket cycles come in whole cycles: aimed for 31.9 s, one
    came back 36 s long and landed 39 mm short). With two, the secant through the last
    two: where the length grows with the aim (cycles added to carry the drift), slower
    than the aim, its fixed point; where it does not so grow (a step of whole cycles), its
    own length again, or, tried already, past it by as much as it grew (or short of it by
    as much as it shrank)."""
    aimed, came = lengths[-1]
    if len(lengths) >= 2:
        aimed_before, came_before = lengths[-2]
        if abs(aimed - aimed_before) > 1e-9:
            slope = (came - came_before) / (aimed - aimed_before)
            fixed = (came - slope * aimed) / (1.0 - slope) if slope < 0.9 else 0.0
            if slope > 0.0 and fixed > 0.0:
                return fixed
    if any(abs(came - a) <= 0.05 * a for a, _ in lengths):
        return came + (came - aimed)
    return came


class Level1:
    """Flies maneuvers through `pilot`. `paper_form`: the session flies the paper's scripts,
    so re-plans use the paper's script for the authority where there is one."""

    def __init__(
        self, settings: Level1Settings, aim: Aim, pilot: Pilot, paper_form: bool = False
    ) -> None:
        self.settings = settings
        self.aim = aim
        self.pilot = pilot
        self.paper_form = paper_form
        self.correction_tf = settings.correction_tf  # what a correction is asked to take
        self.maneuver_index = 0
        self.legs_done = 0  # in all maneuvers so far
        self.corrections = 0
        self._said_not_holding = False  # Level 1 said once why it does not hold to measure
        self.correction_times: list[float] = []  # vehicle time each correction was decided
        self.stops: list[Level1Stop] = []
        # the last time Level 1 met its tolerance: vehicle time, mm and degrees off, or None
        self.met: tuple[float, float, float] | None = None

    def flying_cycles(self) -> None:
        """From now on corrections are flown as bracket cycles (Level 2 flying fastest):
        asked for CYCLES_CORRECTION_TF at most."""
        self.correction_tf = min(self.settings.correction_tf, CYCLES_CORRECTION_TF)

    async def measure(self) -> np.ndarray:
        samples = self.samples()
        here, t = await self.pilot.measure(samples)
        self.aim.pose_t, self.aim.samples = t, samples
        return here

    async def maneuver(self, m: Maneuver, index: int) -> None:
        """Fly maneuver `m` (number `index` of the session) and correct at its end."""
        self.maneuver_index = index
        here = await self.measure()
        if m.target is not None:
            target = target_matrix(*m.target)
        else:
            target = here @ se3.from_gamma(np.asarray(m.gamma))
        self.pilot.target(target, intermediate=False)
        legs_left, first, splits = m.legs, True, 0
        while legs_left > 0:
            script = m.script if first and m.gamma is not None and m.legs == 1 else "general"
            tf = m.tf / m.legs
            # a maneuver given as a relative gamma flies its first leg as given, unaimed
            aimed = not first or m.target is not None
            if (
                aimed
                and not self.pilot.attitude_only()
                and await self._know_the_current(tf, "the leg")
            ):
                here = await self.measure()  # it drifted while it held still
            # the next intermediate target point, from where the vehicle is now
            goal = here @ se3.from_gamma(leg_target(relative_gamma(here, target), legs_left))
            if legs_left > 1:
                self.pilot.target(goal, intermediate=True)
            self.pilot.leg_goal(goal)
            self.aim.schedule()
            aim = self.aim.upstream(here, goal, tf) if aimed else relative_gamma(here, goal)
            ask = LegAsk(
                ((tf, _floats(aim)),),
                script,
                m.eps,
                m.m,
                m.refine,
                paper_form=self.paper_form and m.target is None,
            )
            try:
                if aimed:  # stretched past its aim, it is aimed again (_aimed_plan)
                    plan, _ = await self._aimed_plan(ask, here, goal, self.pilot.attitude_only())
                else:
                    plan = await self._planned(ask)
            except Stalled as err:
                # Newton's own advice, waypoints: the rest in one more leg, from where the
                # vehicle is now (level2-robustness's run 73 stopped here, a leg after its
                # switch stalled at 0.00156 after one step)
                if splits == MAX_LEG_SPLITS:
                    raise SessionAbort(f"planning failed: {err}") from err
                splits, legs_left, first = splits + 1, legs_left + 1, False
                self.pilot.say(
                    f"Level 1: the leg could not be planned ({err}): the rest of the "
                    f"maneuver is flown as {legs_left} legs"
                )
                here = await self.measure()
                continue
            except TooFarForOneScript as err:
                raise SessionAbort(f"planning failed: {err}") from err
            flown = await self._fly(plan, "leg")
            first = False
            here = await self.measure()
            if flown:
                legs_left -= 1
                self.legs_done += 1
            # cut short (Level 2, the watchdog): the same leg again from the measured pose
        await self.correct(target, here)

    async def _planned(self, ask: LegAsk) -> VehiclePlan:
        asked = self.pilot.now()
        plan = await self.pilot.plan(ask)
        now = self.pilot.now()
        self.aim.planned(now, now - asked)
        return plan

    async def _fly(self, plan: VehiclePlan, what: str) -> bool:
        return await self.pilot.fly(plan, what, self.aim.start_at)

    async def correct(self, target: np.ndarray, here: np.ndarray) -> None:
        """From `here`, the last leg's landing as measured, re-plan and measure until within
        tolerance; stopping short of it, say why (in `stops`). (Measured again instead, in a
        current, the vehicle had drifted a POSE period off the landing: 1.6 mm at 16 mm/s,
        and a leg that landed 0.02 mm off took a correction.) An authority of rotations only
        corrects the attitude alone: it cannot move the vehicle, so the position tolerance
        is not its to meet."""
        lv = self.settings
        if not lv.enabled:
            return
        attitude_only = self.pilot.attitude_only()
        if not attitude_only:
            self.warn_of_tracking_noise()
        history: list[float] = []  # the error before each correction: mm (degrees, attitude)
        # each correction: how far it landed from where it was predicted to, and the error it
        # corrected (mm, degrees)
        missed: list[tuple[tuple[float, float], tuple[float, float]]] = []
        self.met = None
        for n in range(lv.max_corrections + 1):
            dp, da = errors(here, target)
            if (attitude_only or dp <= lv.tolerance_mm) and da <= lv.tolerance_deg:
                self.met = (round(self.aim.pose_t, 3), dp, da)
                if n:
                    self.pilot.say(f"Level 1: within tolerance, {dp:.2f} mm, {da:.3f} deg off")
                return
            history.append(da if attitude_only else dp)
            if n == lv.max_corrections:
                why = f"out of corrections ({lv.max_corrections}, [level1] max_corrections)"
                self._stopped_short(why, history, dp, da, attitude_only)
                return
            if len(missed) >= DIVERGED_CORRECTIONS and all(
                self._no_surer_than(*each) for each in missed[-DIVERGED_CORRECTIONS:]
            ):
                scatter, corrected = missed[-1]
                self._stopped_short(
                    f"the last {DIVERGED_CORRECTIONS} corrections each missed their predicted "
                    f"landing by as much as the error they corrected (the last by "
                    f"{scatter[0]:.2f} mm, {scatter[1]:.3f} deg, correcting {corrected[0]:.2f} "
                    f"mm, {corrected[1]:.3f} deg): another would as likely make it worse, so "
                    "staying here",
                    history,
                    dp,
                    da,
                    attitude_only,
                )
                return
            if not attitude_only and await self._know_the_current(
                self.correction_tf, "a correction", dp / 1000
            ):
                here = await self.measure()  # it drifted while it held still
                dp, da = errors(here, target)
            what = (
                f"{da:.3f} deg off target (the attitude only: the vehicle is {dp:.2f} mm from "
                "the target's position, which rotations cannot move it to or from)"
                if attitude_only
                else f"{dp:.2f} mm, {da:.3f} deg off target"
            )
            self.pilot.say(f"Level 1: {what}: correction {n + 1}")
            self.corrections += 1
            self.correction_times.append(round(self.pilot.now(), 3))
            self.aim.schedule()
            # several durations, each aimed upstream of the current for its own length
            durations = [share * self.correction_tf for share in CORRECTION_DURATIONS]
            candidates = tuple((d, _floats(self.aim.upstream(here, target, d))) for d in durations)
            good_enough = (
                math.radians(lv.tolerance_deg) if attitude_only else lv.tolerance_mm / 1000
            )
            ask = LegAsk(
                candidates,
                "general",
                None,
                None,
                True,
                good_enough=GOOD_ENOUGH_SHARE * good_enough,
                paper_form=self.paper_form,
            )
            try:
                plan, (predicted_mm, predicted_deg) = await self._aimed_plan(
                    ask, here, target, attitude_only
                )
            except (TooFarForOneScript, Stalled) as err:
                # where it is, the run may still be within its checks: a session stopped
                # here measured no final pose (level2-robustness's runs 77 and 79: Newton
                # stalled at 5.5e-5 and 3.8e-5 after one step, 1.0 and 0.4 mm off)
                self._stopped_short(
                    f"the correction could not be planned ({err}): staying here",
                    history,
                    dp,
                    da,
                    attitude_only,
                )
                return
            no_closer = (
                predicted_deg >= da
                if attitude_only
                else predicted_mm >= dp and da <= lv.tolerance_deg
            )
            if no_closer:
                landing_text = (
                    f"{predicted_deg:.3f} deg" if attitude_only else f"{predicted_mm:.2f} mm"
                )
                self._stopped_short(
                    f"the best correction is predicted to land {landing_text} off, no "
                    "closer: staying here",
                    history,
                    dp,
                    da,
                    attitude_only,
                )
                return
            predicted = self._landing(here, plan)
            flown = await self._fly(plan, "correction")
            here = await self.measure()
            if flown:
                missed.append((errors(here, predicted), (dp, da)))
            else:  # cut short (Level 2, the watchdog): it landed where it was cut
                missed.clear()

    def _no_surer_than(self, scatter: tuple[float, float], corrected: tuple[float, float]) -> bool:
        """Whether a correction that landed `scatter` (mm, degrees) from its predicted landing
        missed by no less than the error it corrected, each as a share of its tolerance (the
        worse of the two; the attitude alone for rotations only). What the tracking noise
        explains of the position's miss (two measurements' worth) is not held against it.
        On a vehicle whose response the station knows a few per cent off (a body in water,
        identified), a small correction's pushes are as large as a big one's, and such a
        correction lands about as far off as it started: four in a row took park from 0.87
        to 3.15 mm. One such correction is not enough to stop on: the first after a leg
        may meet the vehicle still moving from it, and those after it do better (park on
        the body planned on the kinematics: 69 mm, 82 after one, 25 after four)."""
        lv = self.settings

        def share(mm: float, deg: float) -> float:
            by_attitude = deg / lv.tolerance_deg
            return (
                by_attitude
                if self.pilot.attitude_only()
                else max(mm / lv.tolerance_mm, by_attitude)
            )

        unexplained_mm = max(0.0, scatter[0] - 2 * self.measurement_noise_mm())
        return share(unexplained_mm, scatter[1]) >= share(*corrected)

    async def _aimed_plan(
        self, ask: LegAsk, here: np.ndarray, target: np.ndarray, attitude_only: bool
    ) -> tuple[VehiclePlan, tuple[float, float]]:
        """The flight asked for (a leg, a correction), and where it is predicted to land (mm,
        degrees off `target`). Aimed upstream for each duration asked, it may come back
        stretched far past them all (a lost direction reached by brackets, slower than
        asked, or 8 bits too few for it), and then lands the drift over the rest short: it
        is aimed again, up to MAX_REAIMS times, and the plan predicted to land closest is
        kept, each judged for the start the last one was aimed for (another plan may move
        the start later: Aim.replanning). What is sought is an aim the plan's length
        matches: aimed_again says where to aim next. (Rotations only cannot aim against
        the water: nothing to aim again.) A flight that cannot be planned at all
        raises what the planner said (TooFarForOneScript, Stalled), for the caller to
        answer: a leg is split, a correction stops Level 1."""
        plan = await self._planned(ask)
        plans = [plan]
        lengths: list[tuple[float, float]] = []  # (aimed for, came back) of each plan
        for _ in range(0 if attitude_only else MAX_REAIMS):
            # the duration the plan taken was aimed for (of the several a correction asks;
            # a cut script flown on, the pilot's own, counts as the first)
            aimed_for = ask.candidates[min(plan.candidate, len(ask.candidates) - 1)][0]
            t_f = plan.script.t_f
            if not self.aim.drift.any() or abs(t_f - aimed_for) <= 0.05 * aimed_for:
                break
            lengths.append((aimed_for, t_f))
            again = aimed_again(lengths)
            self.aim.replanning(self.pilot.now())
            ask = replace(
                ask, candidates=((again, _floats(self.aim.upstream(here, target, again))),)
            )
            try:
                plan = await self._planned(ask)
            except (TooFarForOneScript, Stalled):
                break  # aimed again it asks more than one script gives: the plans so far
            plans.append(plan)
        judged = [(p, self._landing_errors(here, target, p)) for p in plans]
        return min(judged, key=lambda pair: pair[1][0])

    def _landing(self, here: np.ndarray, plan: VehiclePlan) -> np.ndarray:
        """Where the plan, flown from `here`, is predicted to land (the current included)."""
        return self.aim.landing(here, se3.from_gamma(plan.predicted_gamma), plan.script.t_f)

    def _landing_errors(
        self, here: np.ndarray, target: np.ndarray, plan: VehiclePlan
    ) -> tuple[float, float]:
        return errors(self._landing(here, plan), target)

    async def _know_the_current(
        self, duration: float, what: str, size_m: float | None = None
    ) -> bool:
        """Before an aimed flight (`what`) of about `duration`: while the water may carry
        the vehicle further than the tolerance over it beyond what the aim allows for (a
        current not measured yet, or within the tracking noise's reach of still water),
        hold still and measure it, up to MAX_CURRENT_HOLD_S. A flight aimed at water it
        did not know landed a current's whole drift off: 1 mm/s over a 48 s correction is
        50 mm, and five such corrections in a row each missed by that. Once the water is
        measured, a correction of `size_m` is not held for when one step of the hold would
        carry the vehicle further than the correction corrects: the longer correction the
        hold then needs is less sure of the water than the one it was to make surer (in
        20 mm/s, a 2 s hold carried the vehicle 40 mm from 4 mm off, the correction back
        took 56 s, and its drift was known less well than the 12 s one's). True if it held."""
        allowance = self.settings.tolerance_mm / 1000
        held = 0.0
        while held < MAX_CURRENT_HOLD_S:
            unknown = self.aim.unknown_drift_m(duration)
            if unknown is not None and unknown <= allowance:
                break
            if unknown is not None and size_m is not None and held == 0.0:
                # a step of the hold and the measurement after it, which it adds
                step_s = CURRENT_HOLD_STEP_S + self.samples() * self.aim.pose_ms / 1000
                carried = self.aim.resting_speed() * step_s
                if carried > max(size_m, allowance):
                    if self._said_not_holding:
                        break
                    self._said_not_holding = True  # once: each correction after is the same
                    self.pilot.say(
                        f"Level 1: the current's drift over {what} is known to "
                        f"{1000 * unknown:.1f} mm, against the {self.settings.tolerance_mm:g}"
                        f" mm tolerance, but a hold of {CURRENT_HOLD_STEP_S:g} s and the "
                        f"measurement after it ({step_s:.1f} s) would carry the vehicle "
                        f"{1000 * carried:.1f} mm, more than the "
                        f"{1000 * size_m:.1f} mm it corrects: not holding"
                    )
                    break
            if held == 0.0:
                reach = "unknown" if unknown is None else f"known to {1000 * unknown:.1f} mm"
                self.pilot.say(
                    f"Level 1: the current's drift over {what} is {reach}, against the "
                    f"{self.settings.tolerance_mm:g} mm tolerance: holding still to measure it"
                )
            await self.pilot.hold_still(CURRENT_HOLD_STEP_S)
            held += CURRENT_HOLD_STEP_S
        return held > 0.0

    def _stopped_short(
        self, reason: str, history: list[float], dp: float, da: float, attitude_only: bool
    ) -> None:
        """Level 1 ends outside its tolerance: why, with what made it worse and the noise."""
        lv = self.settings
        why = [reason]
        unit = "deg" if attitude_only else "mm"
        if len(history) >= 2 and history[-1] > history[-2]:
            why.append(
                f"the last correction made it worse ({history[-2]:.3f} -> {history[-1]:.3f} {unit})"
            )
        off_mm = self.measurement_noise_mm()
        if not attitude_only and off_mm > lv.tolerance_mm / 4:
            why.append(
                f"the tracking noise leaves each measurement about {off_mm:.2f} mm off, against "
                f"a {lv.tolerance_mm:g} mm tolerance"
            )
        text = "; ".join(why)
        tolerance = (
            f"{lv.tolerance_deg:g} deg, attitude only"
            if attitude_only
            else f"{lv.tolerance_mm:g} mm, {lv.tolerance_deg:g} deg"
        )
        self.pilot.say(
            f"Level 1 stops {dp:.2f} mm, {da:.3f} deg off target (tolerance {tolerance}): {text}",
            "warning",
        )
        self.stops.append(
            Level1Stop(
                round(self.pilot.now(), 3),
                self.maneuver_index,
                round(dp, 4),
                round(da, 4),
                text,
            )
        )

    def held(
        self, final: np.ndarray, target: np.ndarray, final_t: float, referred_back_s: float = 0.0
    ) -> None:
        """The session's final pose, measured after the hold (`referred_back_s` seconds later,
        referred back along the drift to the landing: LinkPilot.measure_landing): where it is
        outside the tolerance Level 1 met, say why (the vehicle drifted while the props were
        held at zero, or the measurement is as noisy as any), so that every end outside the
        tolerance has its reason."""
        lv = self.settings
        if not lv.enabled or self.met is None:
            return
        dp, da = errors(final, target)
        attitude_only = self.pilot.attitude_only()
        if (attitude_only or dp <= lv.tolerance_mm) and da <= lv.tolerance_deg:
            return
        met_t, met_dp, met_da = self.met
        held_s = final_t - met_t
        pushed = self.aim.push is not None
        if pushed:
            drift = 1000 * float(np.linalg.norm(self.aim.resting_drift(final)))
        else:
            drift = float(np.linalg.norm(self.aim.current_mm_s()))
        carrier = "the push a stuck prop leaves" if pushed else "the current"
        held, resting = (
            ("props at rest",) * 2 if pushed else ("props held at zero", "props at zero")
        )
        noise_mm = self.measurement_noise_mm()
        met = f"it met the tolerance at t={met_t:.2f} s ({met_dp:.2f} mm, {met_da:.3f} deg off); "
        if referred_back_s:
            why = (
                f"{met}the final measurement, taken {referred_back_s:.2f} s later with the "
                f"{resting} and referred back along the drift with {carrier} (about "
                f"{drift:.1f} mm/s) to the landing, is as noisy as any: the tracking noise "
                f"leaves a measurement about {noise_mm:.2f} mm off"
            )
        elif noise_mm > drift * held_s:
            # a final measurement a tenth of a second later: its own noise, not a drift
            why = (
                f"{met}the final measurement, {held_s:.2f} s later with the {resting}, is "
                f"as noisy as any: the tracking noise leaves a measurement about "
                f"{noise_mm:.2f} mm off"
                + (
                    f", and {carrier} (about {drift:.1f} mm/s) moved it about "
                    f"{drift * held_s:.2f} mm"
                    if drift > 0.05
                    else ""
                )
            )
        else:
            why = (
                f"{met}then, with the {held} for {held_s:.2f} s until the final "
                f"measurement, it drifted"
                + (f" with {carrier} (about {drift:.1f} mm/s)" if drift > 0.05 else "")
            )
        self.pilot.say(
            f"Level 1 ends {dp:.2f} mm, {da:.3f} deg off target (tolerance "
            f"{lv.tolerance_mm:g} mm, {lv.tolerance_deg:g} deg): {why}",
            "warning",
        )
        self.stops.append(
            Level1Stop(round(final_t, 3), self.maneuver_index, round(dp, 4), round(da, 4), why)
        )

    def samples(self) -> int:
        """POSEs averaged for a measurement: `[level1] pose_samples`, or with it "auto" as
        many as leave one off by half the position tolerance for the tracking noise
        measured so far (12 sigma^2 / tolerance^2: sigma on each of 3 axes, averaged over
        n), at most MAX_POSE_SAMPLES; one while no noise is measured."""
        fixed = self.settings.pose_samples
        if fixed is not None:
            return fixed
        return min(MAX_POSE_SAMPLES, max(1, self._samples_needed()))

    def _sigma_mm(self) -> float:
        """The tracking noise as measured so far: a POSE's scatter on each axis (mm)."""
        return 1000 * self.aim.current.tracking_noise()

    def _samples_needed(self) -> int:
        return math.ceil(12 * (self._sigma_mm() / self.settings.tolerance_mm) ** 2)

    def measurement_noise_mm(self) -> float:
        """How far off a measurement (the mean of samples() POSEs) is for the tracking
        noise alone: a POSE's scatter on each of 3 axes, averaged over the samples."""
        return self._sigma_mm() * math.sqrt(3 / self.samples())

    def warn_of_tracking_noise(self) -> None:
        """Say so when the tracking system's noise leaves a measurement off by more than
        half the tolerance: Level 1 then chases the noise; and how many POSEs would do (or,
        with pose_samples "auto", how many each measurement now takes)."""
        lv = self.settings
        sigma_mm = self._sigma_mm()
        one_mm = sigma_mm * math.sqrt(3)
        needed = self._samples_needed()
        if lv.pose_samples is None and 1 < needed <= MAX_POSE_SAMPLES:
            self.pilot.say(
                f"Level 1: the tracking system's noise ({sigma_mm:.2f} mm a POSE on each axis) "
                f"leaves one POSE {one_mm:.2f} mm off, more than half the {lv.tolerance_mm:g} "
                f"mm tolerance: each measurement is the mean of {needed} POSEs"
            )
            return
        off_mm = self.measurement_noise_mm()
        if off_mm <= lv.tolerance_mm / 2:
            return
        advice = (
            f"[level1] pose_samples = {needed} would do"
            if needed <= MAX_POSE_SAMPLES
            else f"even {MAX_POSE_SAMPLES} POSEs (the most) need a tolerance of "
            f"{2 * sigma_mm * math.sqrt(3 / MAX_POSE_SAMPLES):.2f} mm"
        )
        self.pilot.say(
            f"Level 1: the tracking system's noise ({sigma_mm:.2f} mm a POSE on each axis) "
            f"leaves a measurement of {self.samples()} POSE(s) {off_mm:.2f} mm off, more "
            f"than half the {lv.tolerance_mm:g} mm tolerance: {advice}",
            "warning",
        )
