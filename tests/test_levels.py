"""Level 1 and Level 2 driven directly, against the emulator in this process on its virtual
clock: no link, no pty, no station process. What they decide is checked on the vehicle's
true pose and on the authority they leave."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

import protocol as p
from firmware_sim import EmulatorConfig
from protocol.vehicle import Calibration
from station.planning import se3
from station.planning.actuators import PropModel, VehiclePlan
from station.planning.authority import Authority
from station.planning.poses import errors
from station.planning.refine import Refined, Stalled
from station.session.control.aim import Aim
from station.session.control.current import StillWaterCurrent
from station.session.control.errors import SessionAbort
from station.session.control.health import Failsafe, HealthMonitor, PropHealthChanged
from station.session.control.level1 import Level1
from station.session.control.level2 import Level2
from station.session.spec.config import Level1Settings, Maneuver
from tests.tank import Tank, TankPilot

PARK = Maneuver(script="park-a", gamma=(0, 0, 0, 0, 0.05, 0), tf=16, eps=0.05, m=7)
PROPS = PropModel(0.3, 0.1)  # the emulator's own lag and delay


def _level1(settings: Level1Settings, tank: Tank) -> tuple[Level1, TankPilot]:
    current = StillWaterCurrent(1.0)
    pilot = TankPilot(tank, Authority.parse("a"), PROPS, current)
    aim = Aim(current, 50.0, 100, PROPS.settle_s + 0.04)
    return Level1(settings, aim, pilot), pilot


def _park(tank: Tank, settings: Level1Settings) -> tuple[Level1, TankPilot, np.ndarray]:
    """Example (a)'s park flown on `tank` with Level 1 as `settings` say: Level 1, its pilot
    and how far the vehicle moved (truth)."""
    start = tank.true_position()
    level1, pilot = _level1(settings, tank)
    asyncio.run(level1.maneuver(PARK, 1))
    return level1, pilot, tank.true_position() - start


def test_level1_parks_the_vehicle_within_its_tolerance_on_the_true_pose() -> None:
    """The park of Example (a): one leg, then corrections from the measured pose until the
    vehicle is within 0.5 mm; the emulator's own body says where it is."""
    tank = Tank()
    start = tank.true_position()
    settings = Level1Settings(tolerance_mm=0.5, tolerance_deg=0.1, max_corrections=4)
    level1, pilot = _level1(settings, tank)
    asyncio.run(level1.maneuver(PARK, 1))
    moved = tank.true_position() - start
    assert np.linalg.norm(moved - [0, 0.05, 0]) < 0.5e-3, moved
    assert pilot.flights[0] == "leg" and level1.legs_done == 1
    assert level1.corrections == len(pilot.flights) - 1 <= 4
    assert level1.stops == []


def _park_in_a_noisy_current(seed: int) -> tuple[Level1, TankPilot, np.ndarray]:
    """Example (a)'s park in 1 mm/s along surge (which it reaches by brackets alone), under
    0.5 mm of tracking noise, Level 1 to 2 mm: Level 1, its pilot and how far the vehicle
    moved (truth)."""
    tank = Tank(EmulatorConfig(pendulum_tau_s=0.0, pose_noise_mm=0.5, seed=seed))
    tank.emu.current = (0.001, 0.0, 0.0)
    return _park(tank, Level1Settings(tolerance_mm=2.0, tolerance_deg=0.5, max_corrections=4))


def test_level1_measures_the_current_before_it_aims_a_correction_at_it() -> None:
    """Park in 1 mm/s of current under a tracking system 0.5 mm noisy a POSE: the still
    spells before the first correction are too short for the current to stand out of the
    noise, so a correction aimed then would take the water for still and land a whole
    correction's drift off (about 13 to 20 mm here, over seeds 1 to 8). Level 1 holds still
    until the drift over a correction is known within its tolerance (at most 10 s), aims
    upstream of it, and parks within its 2 mm."""
    level1, pilot, moved = _park_in_a_noisy_current(seed=5)
    holds = [text for text in pilot.said if "holding still to measure it" in text]
    assert holds and "the current's drift over a correction is" in holds[0], pilot.said
    assert np.linalg.norm(level1.aim.current_mm_s() - np.array([1.0, 0, 0])) < 0.1
    assert np.linalg.norm(moved - [0, 0.05, 0]) < 2e-3, (moved, pilot.said)
    assert level1.stops == [], pilot.said


def test_a_correction_stretched_past_its_aim_is_aimed_again_for_its_own_length() -> None:
    """The same park in a current, another seed: after the hold the vehicle is off along
    surge, which Example (a) reaches by brackets alone; the correction, aimed upstream for
    9.6 to 18 s, comes back stretched past 200 s, over which the current carries the
    vehicle as many mm past its aim. Aimed again for its own length, it lands within the
    2 mm (not aimed again, Level 1 stopped 24 mm off: no correction predicted to land
    closer)."""
    level1, pilot, moved = _park_in_a_noisy_current(seed=4)
    assert max(pilot.durations) > 10 * level1.settings.correction_tf, pilot.durations
    assert np.linalg.norm(moved - [0, 0.05, 0]) < 2e-3, (moved, pilot.said)
    assert level1.stops == [], pilot.said


@pytest.mark.parametrize("seed", [0, 3])
def test_level1_averages_as_many_poses_as_the_tracking_noise_needs(seed: int) -> None:
    """Park to 0.5 mm under 0.5 mm of tracking noise a POSE: one POSE a measurement is
    about 0.9 mm off, and Level 1 chases the noise until it runs out of corrections (these
    seeds: 1.56 and 1.42 mm off, truth). With pose_samples "auto" it takes,
    once a still spell has shown the noise, as many POSEs as leave a measurement off by half
    the tolerance, says so, and meets its tolerance."""

    def park(samples: int | None) -> tuple[Level1, TankPilot, np.ndarray]:
        tank = Tank(EmulatorConfig(pendulum_tau_s=0.0, pose_noise_mm=0.5, seed=seed))
        settings = Level1Settings(
            tolerance_mm=0.5, tolerance_deg=0.1, max_corrections=4, pose_samples=samples
        )
        return _park(tank, settings)

    one, _, _ = park(1)
    assert one.stops and "out of corrections" in one.stops[0].why
    auto, pilot, moved = park(None)
    assert auto.stops == [] and auto.met is not None, pilot.said
    assert pilot.samples[0] == 1 and min(pilot.samples[1:]) >= 5, pilot.samples
    assert any("each measurement is the mean of" in text for text in pilot.said), pilot.said
    assert 1000 * np.linalg.norm(moved - [0, 0.05, 0]) < 1.0


def test_level1_out_of_corrections_says_so_and_keeps_the_stop() -> None:
    tank = Tank()
    settings = Level1Settings(tolerance_mm=1e-6, tolerance_deg=0.1, max_corrections=0)
    level1, pilot = _level1(settings, tank)
    asyncio.run(level1.maneuver(PARK, 1))
    (stop,) = level1.stops
    assert stop.maneuver == 1 and "out of corrections (0" in stop.why
    assert pilot.flights == ["leg"]
    assert any(text.startswith("Level 1 stops") for text in pilot.said)


def test_level1_stops_when_its_corrections_miss_by_what_they_correct() -> None:
    """A vehicle that moves 2.5 times as far as the station's calibration says (200 units
    per m/s, not 500): each flight overshoots by 150 %, so each correction lands further
    off than it started (75, 113, 169 mm ...). After two corrections in a row that missed
    their predicted landing by as much as the error they corrected, Level 1 stays where
    it is and says why, instead of flying the other two (which would end about 380 mm
    off)."""
    tank = Tank(EmulatorConfig(pendulum_tau_s=0.0, trans_units_per_m_s=200))
    settings = Level1Settings(tolerance_mm=0.5, tolerance_deg=0.1, max_corrections=4)
    level1, pilot, moved = _park(tank, settings)
    assert pilot.flights == ["leg", "correction", "correction"]
    (stop,) = level1.stops
    assert "the last 2 corrections each missed their predicted landing" in stop.why, stop.why
    assert "another would as likely make it worse, so staying here" in stop.why
    off_mm = 1000 * np.linalg.norm(moved - [0, 0.05, 0])
    assert stop.position_error_mm == pytest.approx(off_mm, abs=0.01)
    assert 150 < off_mm < 190, off_mm


def test_a_correction_cut_short_is_not_held_against_the_next() -> None:
    """The same vehicle, each correction reported cut short (as Level 2 or the watchdog cut
    one): it landed where it was cut, not where it was aimed, so it says nothing of how far
    corrections miss, and Level 1 flies all four before it stops."""
    tank = Tank(EmulatorConfig(pendulum_tau_s=0.0, trans_units_per_m_s=200))
    settings = Level1Settings(tolerance_mm=0.5, tolerance_deg=0.1, max_corrections=4)
    level1, pilot = _level1(settings, tank)
    fly = pilot.fly

    async def cut_short(plan: VehiclePlan, what: str, start_at: float) -> bool:
        flown = await fly(plan, what, start_at)
        return flown and what != "correction"

    pilot.fly = cut_short  # type: ignore[method-assign]
    asyncio.run(level1.maneuver(PARK, 1))
    assert pilot.flights == ["leg"] + ["correction"] * 4
    (stop,) = level1.stops
    assert "out of corrections" in stop.why, stop.why


def test_level1_flies_a_maneuver_in_legs_to_intermediate_points() -> None:
    tank = Tank()
    level1, pilot = _level1(Level1Settings(enabled=False), tank)
    two = Maneuver(script="general", target=(0.0, 0.02, 0.0, 0.0), tf=24, legs=2)
    asyncio.run(level1.maneuver(two, 1))
    assert pilot.flights == ["leg", "leg"] and level1.legs_done == 2
    assert len(pilot.targets) == 2  # the maneuver's target, then the one intermediate point


def test_level1_corrects_the_attitude_alone_with_rotations_only() -> None:
    """The tank experiment's authority, the roll and pitch pairs: not controllable on SE(3),
    but on SO(3). The leg is planned for props quicker than the vehicle's (lag 0.3 s, not
    0.45), so it lands off; Level 1 corrects the attitude with the same two pairs, and leaves
    the position (which rotations cannot move) out of its tolerance."""
    tank = Tank(EmulatorConfig(pendulum_tau_s=0.0, lag_s=0.45, delay_s=0.1))
    believed = PropModel(0.3, 0.1)
    current = StillWaterCurrent(1.0)
    pilot = TankPilot(tank, Authority.parse("A1,A2"), believed, current)
    assert pilot.attitude_only()
    aim = Aim(current, 50.0, 100, believed.settle_s + 0.04)
    settings = Level1Settings(tolerance_mm=1e-6, tolerance_deg=0.02, max_corrections=4)
    level1 = Level1(settings, aim, pilot)
    yaw = Maneuver(script="general", gamma=(0, 0, 0.05, 0, 0, 0), tf=12)
    start = tank.true_pose()
    asyncio.run(level1.maneuver(yaw, 1))
    assert pilot.flights[0] == "leg" and level1.corrections >= 1, pilot.said
    assert level1.stops == [], pilot.said
    target = start @ se3.from_gamma(np.array([0, 0, 0.05, 0, 0, 0]))
    _, off_deg = errors(tank.true_pose(), target)
    assert off_deg <= 0.02, pilot.said
    assert any("attitude only" in text for text in pilot.said)


def test_the_health_monitor_turns_status_into_one_event_each() -> None:
    health = HealthMonitor()
    fs = p.Status(time_ms=1000, mode=p.Mode.FAILSAFE)
    health.status(fs)
    health.status(p.Status(time_ms=1050, mode=p.Mode.FAILSAFE))  # the same trip
    health.status(p.Status(time_ms=1100, mode=p.Mode.FAILSAFE, prop_ok=0b011111))
    assert health.pending() == Failsafe(1.0)
    change = health.pending()
    assert change == PropHealthChanged(1.1, 0b111111, 0b011111)
    assert isinstance(change, PropHealthChanged) and change.failed == [6]
    assert health.pending() is None
    health.rearmed(1.2)
    health.status(p.Status(time_ms=1150, mode=p.Mode.FAILSAFE, prop_ok=0b011111))  # stale
    assert health.pending() is None and health.failsafe is None


def test_the_health_monitor_folds_the_changes_not_yet_taken_into_one() -> None:
    """Whoever takes a change decides on it alone: it is the net change since the last one
    taken, to the latest health, in the place of the first; a change back is none."""
    health = HealthMonitor()
    health.status(p.Status(time_ms=1000, prop_ok=0b101111))  # prop 5 fails
    health.status(p.Status(time_ms=1100, mode=p.Mode.FAILSAFE, prop_ok=0b101111))
    health.status(p.Status(time_ms=1200, prop_ok=0b001111))  # ... and prop 6
    assert health.pending() == PropHealthChanged(1.0, 0b111111, 0b001111)
    assert health.pending() == Failsafe(1.1)
    health.status(p.Status(time_ms=1300, prop_ok=0b101111))  # prop 6 recovers
    health.status(p.Status(time_ms=1400, prop_ok=0b001111))  # ... and fails again
    assert health.pending() is None and health.prop_ok == 0b001111
    health.status(p.Status(time_ms=1500, mode=p.Mode.FAILSAFE, prop_ok=0b000111))
    assert health.take_change() == PropHealthChanged(1.5, 0b001111, 0b000111)
    assert health.take_trip() is None  # the trip at 1.1 s is still not answered: no new one
    health.rearmed(1.6)
    health.status(p.Status(time_ms=1700, mode=p.Mode.FAILSAFE, prop_ok=0b000111))
    assert health.take_trip() == Failsafe(1.7) and health.pending() is None


def _switch(level2: Level2, tank: Tank):
    change = tank.health.take_change()
    assert change is not None
    return level2.switch(change, tank.health, tank.now, _settled(tank), Calibration())


def _settled(tank: Tank):
    async def settle() -> None:
        tank.run_for(PROPS.settle_s)

    return settle


def test_level2_takes_the_authority_the_healthy_props_leave() -> None:
    """The yaw pair fails one prop after the other: one switch, to Example (b)."""
    tank = Tank()
    level2 = Level2("a", lambda text, level: None)
    tank.send(p.SimFault(5, p.FaultKind.DEAD))
    tank.run_for(0.2)
    tank.send(p.SimFault(6, p.FaultKind.DEAD))
    change = tank.health.take_change()  # prop 5's: prop 6's comes while the props spin down
    assert change is not None and change.failed == [5] and level2.answers(change)
    switch = asyncio.run(
        level2.switch(change, tank.health, tank.now, _settled(tank), Calibration())
    )
    assert str(level2.authority) == "{A1, A2, A4}" and switch.new == "{A1, A2, A4}"
    assert switch.reason == "prop 5 failed, prop 6 failed" and len(level2.switches) == 1
    assert tank.health.take_change() is None


def test_level2_flies_the_props_own_authority_where_the_declared_one_is_lost() -> None:
    """Example (a) loses its pitch pair: {A1, A3} is left of it, never controllable, but the
    roll and yaw pairs still push {A1, A3, A5, A6}, which is: Level 2 takes that."""
    tank = Tank()
    said: list[str] = []
    level2 = Level2("a", lambda text, level: said.append(text))
    for prop in (3, 4):
        tank.send(p.SimFault(prop, p.FaultKind.DEAD))
    tank.run_for(0.2)
    switch = asyncio.run(_switch(level2, tank))
    assert str(level2.authority) == "{A1, A3, A5, A6}" and switch.new == "{A1, A3, A5, A6}"
    assert any("the session's authority {A1, A3} is not controllable" in s for s in said)


def test_level2_refuses_an_authority_that_is_not_controllable() -> None:
    """The pitch and yaw pairs lost: the roll pair alone pushes {A1, A6}, and its bracket
    A5; never controllable, whatever authority the session declared."""
    tank = Tank()
    level2 = Level2("a", lambda text, level: None)
    for prop in (3, 4, 5, 6):
        tank.send(p.SimFault(prop, p.FaultKind.DEAD))
    tank.run_for(0.2)
    with pytest.raises(SessionAbort, match=r"the authority \{A1\} is not controllable"):
        asyncio.run(_switch(level2, tank))
    assert level2.switches[-1].reason.startswith("prop 3 failed, prop 4 failed")
    assert str(level2.authority) == "{A1, A2, A3, A4}"  # not taken


def test_level2_holds_the_partner_of_a_stuck_prop_and_flies_the_props_left() -> None:
    """Prop 5 stuck at 20 units: prop 6, held at 20, cancels the yaw pair's yaw; the push
    left is sway alone, and prop 6 is no longer free to fly (no P6 in the authority)."""
    tank = Tank(EmulatorConfig(pendulum_tau_s=0.0))
    said: list[str] = []
    level2 = Level2("props", lambda text, level: said.append(text))
    tank.send(p.SimFault(5, p.FaultKind.STUCK, 20))
    tank.run_for(0.2)
    switch = asyncio.run(_switch(level2, tank))
    hold = level2.hold
    assert hold is not None and hold.stuck == {5: 20} and hold.held == {6: 20}
    assert hold.left == pytest.approx((0, 0, 0, 0, 0.040, 0))
    assert str(level2.authority) == "{A1, A2, A4, A6}" == switch.new
    assert any(
        "prop 6 held at 20 units against prop 5's yaw; left, a constant push of sway +0.040" in s
        for s in said
    )


def test_level2_refuses_a_failed_pair_that_spins_apart() -> None:
    """Both yaw props failed, stuck at 20 and 10 units: nothing cancels the pair's yaw, and
    the station flies against translations only."""
    tank = Tank(EmulatorConfig(pendulum_tau_s=0.0))
    level2 = Level2("props", lambda text, level: None)
    tank.send(p.SimFault(5, p.FaultKind.STUCK, 20))
    tank.send(p.SimFault(6, p.FaultKind.STUCK, 10))
    tank.run_for(0.2)
    with pytest.raises(SessionAbort, match="nothing cancels its yaw") as err:
        asyncio.run(_switch(level2, tank))
    assert str(err.value).startswith("prop 5 is stuck at 20 units, prop 6 is stuck at 10 units")
    assert level2.hold is None


class _StallingPilot(TankPilot):
    """A pilot whose planner's Newton stalls on the flights `stalls` names by number (1:
    the first plan asked for), as the planner says it: Stalled, with where it stopped."""

    def __init__(self, tank: Tank, stalls: set[int]) -> None:
        self.current = StillWaterCurrent(1.0)
        super().__init__(tank, Authority.parse("a"), PROPS, self.current)
        self.stalls = stalls
        self.asked = 0

    async def plan(self, ask):  # type: ignore[no-untyped-def]
        self.asked += 1
        plan = await super().plan(ask)
        if self.asked in self.stalls:
            refined = Refined(plan.script, 1, 1.56e-3)
            raise Stalled("cycles: Newton refinement stalled at terminal error 0.00156", refined)
        return plan


def _level1_on(pilot: TankPilot, settings: Level1Settings) -> Level1:
    return Level1(settings, Aim(pilot.current, 50.0, 100, PROPS.settle_s + 0.04), pilot)


def test_a_leg_newton_cannot_plan_is_flown_as_two_and_the_vehicle_parks() -> None:
    """Newton stalls on the maneuver's one leg: the session is not stopped ("planning
    failed"), the rest of the maneuver is flown as one more leg from where the vehicle is,
    as the planner's own advice says (waypoints), and Level 1 parks it."""
    tank = Tank()
    start = tank.true_position()
    pilot = _StallingPilot(tank, stalls={1})
    level1 = _level1_on(pilot, Level1Settings(tolerance_mm=0.5, tolerance_deg=0.1))
    asyncio.run(level1.maneuver(PARK, 1))
    assert any("the rest of the maneuver is flown as 2 legs" in t for t in pilot.said)
    assert pilot.flights[:2] == ["leg", "leg"] and level1.legs_done == 2
    assert 1000 * np.linalg.norm(tank.true_position() - start - [0, 0.05, 0]) < 0.5


def test_a_correction_newton_cannot_plan_stops_level1_not_the_session() -> None:
    """Every correction stalls: Level 1 stops where the vehicle is and says why, in
    numbers; the session goes on to measure its final pose (a run within its checks still
    passes)."""
    tank = Tank()
    pilot = _StallingPilot(tank, stalls=set(range(2, 100)))
    settings = Level1Settings(tolerance_mm=1e-6, tolerance_deg=0.1, max_corrections=3)
    level1 = _level1_on(pilot, settings)
    asyncio.run(level1.maneuver(PARK, 1))  # no SessionAbort
    (stop,) = level1.stops
    assert "the correction could not be planned (cycles: Newton refinement stalled at " in stop.why
    assert pilot.flights == ["leg"]


def test_a_leg_that_stalls_every_time_stops_the_session_after_three_splits() -> None:
    pilot = _StallingPilot(Tank(), stalls=set(range(1, 100)))
    level1 = _level1_on(pilot, Level1Settings(tolerance_mm=0.5, tolerance_deg=0.1))
    with pytest.raises(SessionAbort, match="planning failed: cycles: Newton refinement stalled"):
        asyncio.run(level1.maneuver(PARK, 1))
    assert pilot.asked == 4 and pilot.flights == []
