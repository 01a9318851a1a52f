"""Level 2 flying as fast as the verdict says physics allows (`[level2] fly = "fastest"`):
after a switch, what the props left push, and a lost direction as the cycles of its
bracket (station/planning/cycle_script.py) instead of the paper's slow sinusoids."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from protocol.vehicle import Calibration
from station.planning import se3
from station.planning.actuators import PropModel, VehiclePlan
from station.planning.authority import Authority
from station.planning.commands import command_range
from station.planning.cycle_script import cycle_script, cycles_fly
from station.planning.flow import exact_flow
from station.planning.planner import plan
from station.planning.refine import Stalled, refine
from station.session.control.aim import Aim
from station.session.control.leg_planner import best_leg, refined_enough
from station.session.control.level1 import LegAsk, Level1, aimed_again
from station.session.runner import SessionRunner
from station.session.spec.config import Level1Settings, SessionError, load, loads
from tests.session_helpers import SESSIONS

YAW_PAIR_LOST = Authority.from_healthy_props({1, 2, 3, 4})  # {A1, A2, A4, A6}
SWAY_33_MM = np.array([0, 0, 0, 0, 0.033, 0])


def _refined(gamma: np.ndarray, t_f: float):
    return refine(cycle_script(YAW_PAIR_LOST, gamma, t_f, Calibration(), 0.3)).script


def test_which_authorities_cycles_fly() -> None:
    assert cycles_fly(YAW_PAIR_LOST)  # yaw by [roll, pitch], sway by [roll, heave]
    assert cycles_fly(Authority.from_healthy_props({1, 2, 3, 4, 6}))  # prop 5 lost alone
    assert not cycles_fly(Authority.parse("full"))  # nothing lost
    # Example (b): sway only by the double bracket [[roll, pitch], surge]: the paper's (10)
    assert not cycles_fly(Authority.parse("b"))


def test_33_mm_of_sway_after_the_yaw_pair_s_loss_in_16_s_within_8_bits() -> None:
    """What the yaw pair's loss leaves park-yaw-failure: 33 mm of sway. Two cycles of roll
    and heave over the 16 s asked, landing exactly on the exact flow, within 8 bits unstretched;
    the general planner on the same authority needs 17.6 s, script (10) on Example (b) 85 s."""
    script = _refined(SWAY_33_MM, 16.0)
    assert script.t_f == pytest.approx(16.0) and script.params["M"] == 2
    assert np.abs(se3.gamma(exact_flow(script)) - SWAY_33_MM).max() < 1e-9
    assert command_range(script, YAW_PAIR_LOST).fits
    general = plan("general", tuple(SWAY_33_MM), 16.0, 0.1, None, YAW_PAIR_LOST, stretch=True)
    assert general.script.t_f > 17.0


def test_a_target_that_asks_more_gets_more_cycles_at_up_to_the_verdicts_reach() -> None:
    """20 cm of sway asked in 16 s: more than two cycles of 8 s carry (11 mm/s at most), so
    they are lengthened to 10 s (14.3 mm/s at most; 17.5 at 12 s, the verdict's reach)."""
    script = _refined(np.array([0, 0, 0, 0, 0.2, 0]), 16.0)
    assert script.t_f == pytest.approx(20.0) and script.params["T"] == pytest.approx(10.0)
    assert 0.2 / script.t_f <= 0.0143
    assert command_range(script, YAW_PAIR_LOST).fits


def test_a_newton_that_stalls_well_within_what_a_leg_needs_is_flown() -> None:
    """Asked for an error below what float arithmetic gives, Newton stalls; the stall is a
    plan when its error is within a quarter of the leg's good_enough, a refusal else."""
    cycles = cycle_script(YAW_PAIR_LOST, SWAY_33_MM, 16.0, Calibration(), 0.3)
    with pytest.raises(Stalled) as err:
        refined_enough(cycles, good_enough=0.0, tol=1e-30)
    stalled = err.value.refined
    assert 0 < stalled.error < 1e-9
    script = refined_enough(cycles, good_enough=4 * stalled.error, tol=1e-30)
    assert np.abs(se3.gamma(exact_flow(script)) - SWAY_33_MM).max() < 1e-9


def test_level2_fly_takes_declared_or_fastest(tmp_path) -> None:
    text = (SESSIONS / "park-yaw-failure.toml").read_text()
    assert loads(text, tmp_path / "s.toml").level2_fly == "declared"
    assert loads(text, tmp_path / "s.toml", [("level2.fly", "fastest")]).level2_fly == "fastest"
    with pytest.raises(SessionError) as err:
        loads(text, tmp_path / "s.toml", [("level2.fly", "quick")])
    assert str(err.value) == "s.toml: level2.fly: must be 'declared' or 'fastest', got 'quick'"


async def _in_the_current(tmp_path, fly: str) -> dict:
    session = load(
        SESSIONS / "park-yaw-failure.toml",
        [("level2.fly", fly), ("current.speed_mm_s", 10.0), ("current.heading_deg", 200.0)],
    )
    return (await SessionRunner(session, None, tmp_path / fly).run()).summary()  # lockstep


@pytest.mark.asyncio
async def test_the_yaw_pair_lost_in_10_mm_s_of_water_parks_flying_fastest(tmp_path) -> None:
    """park-yaw-failure in 10 mm/s of water (9.4 of it across the vehicle, 2.7 along):
    flying the session's Example (b) after the switch, script (10) cannot carry the drift
    ("too far for one script"); flying what the props left push, cycles of roll and heave
    park it within the session's 2 mm, its corrections asked for 12 s at most."""
    declared = await _in_the_current(tmp_path, "declared")
    (stop,) = declared["level1_stops"]  # Level 1 stops there; the final pose is measured
    assert not declared["passed"] and "too far from the identity" in stop["why"]
    assert declared["final"]["position_error_mm"] > 100
    fastest = await _in_the_current(tmp_path, "fastest")
    assert fastest["passed"], fastest["checks"]
    assert fastest["switches"][0]["new"] == "{A1, A2, A4, A6}"
    after = fastest["plans"][1:]
    assert [p["script"] for p in after] == ["cycles (refined)"] * len(after)
    corrections = [p for p in after if p["t"] > after[0]["t"] + after[0]["t_f"]]
    assert all(p["t_f"] <= 12.0 for p in corrections)  # the session's correction_tf is 60
    assert fastest["final"]["position_error_mm"] <= 2.0


class _Water:
    """A current already measured, for the aim (what StillWaterCurrent gives after a still
    spell): 13 mm/s across the vehicle, and no known push."""

    push = None

    def velocity(self) -> np.ndarray:
        return np.array([0.0, 0.013, 0.0])

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        return self.velocity(), np.zeros(3)


class _Planner:
    """Level 1's pilot as far as planning goes: the first plan comes back lengthened past
    the duration its own candidate was aimed for; every ask is kept."""

    def __init__(self, first: VehiclePlan) -> None:
        self.first, self.asks = first, []

    def now(self) -> float:
        return 0.0

    async def plan(self, ask: LegAsk) -> VehiclePlan:
        self.asks.append(ask)
        if len(self.asks) == 1:
            return self.first
        ((duration, _),) = ask.candidates
        return replace(self.first, script=replace(self.first.script, t_f=duration), candidate=0)


@pytest.mark.asyncio
async def test_a_flight_longer_than_its_own_aim_is_aimed_again_though_another_matches() -> None:
    """A correction asks for 12, 15, 18 and 9.6 s; the plan taken was aimed for 9.6 s and
    came back 12 s long (a cycle lengthened). That it matches the 12-s candidate does not
    make it aimed for 12 s: it is aimed again, for its own length, and stays 12 s long."""
    base = best_leg(
        LegAsk(((12.0, (0, 0, 0, 0, 0.001, 0)),), "general", None, None, True).request(
            Authority.parse("full"), PropModel(0.3, 0.1), 50.0, Calibration(), True
        )
    )
    first = replace(base, script=replace(base.script, t_f=12.0), candidate=3)
    pilot = _Planner(first)
    level1 = Level1(Level1Settings(), Aim(_Water(), 50.0, 100, 1.0), pilot)
    durations = (12.0, 15.0, 18.0, 9.6)
    ask = LegAsk(tuple((d, (0, 0, 0, 0, 0.001, 0)) for d in durations), "general", None, None, True)
    await level1._aimed_plan(ask, np.eye(4), np.eye(4), attitude_only=False)
    assert len(pilot.asks) == 2  # aimed again once, then its length is its aim's
    ((again, _),) = pilot.asks[1].candidates
    assert again == pytest.approx(12.0)


def test_a_flight_whose_length_grows_with_its_aim_is_aimed_for_where_they_meet() -> None:
    """The aims Level 1 tries for a flight that comes back longer than aimed: its own length
    first; then, where the length grows with the aim (cycles added to carry the drift: here
    half as fast, 0.5 aim + 8 s), the secant's fixed point (16 s, where the length is the
    aim); where the length is a step of whole cycles (it did not grow), its own length, and
    where that was tried, past it by as much as it grew."""
    assert aimed_again([(9.6, 12.8)]) == pytest.approx(12.8)
    assert aimed_again([(9.6, 12.8), (12.8, 14.4)]) == pytest.approx(16.0)
    assert aimed_again([(24.0, 36.0), (36.0, 36.0)]) == pytest.approx(36.0)
    assert aimed_again([(24.0, 36.0), (30.0, 36.0)]) == pytest.approx(36.0)
    assert aimed_again([(48.0, 60.0), (36.0, 48.0)]) == pytest.approx(60.0)
    assert aimed_again([(12.0, 24.0), (24.0, 60.0)]) == pytest.approx(60.0)  # faster than aimed
