"""A prop that fails STUCK at a speed other than 0 keeps pushing the vehicle. Its partner,
held at the same speed, cancels the pair's rotation; what is left is a translation fixed in
the body, which the station flies against (planned into every forecast, taken off the
current's estimate, aimed for while the vehicle rests), where physics allows: park-stuck
parks. Where the props left cannot reach what is left, the run is infeasible at the switch;
where nothing cancels a rotation (both props of a pair failed and spinning apart), it stops."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from protocol import FaultKind
from protocol.vehicle import Calibration
from station.campaign.spec import load_campaign
from station.session.control.stuck import HoldAgainst, hold_against, stuck_push
from station.session.runner import SessionRunner
from station.session.spec.bundled_files import bundled
from station.session.spec.config import Fault, load
from tests.session_helpers import SESSIONS, run_session, truth

YAW_PAIR_5_FAILED = 0b101111  # STATUS's prop_ok with prop 5 failed


def test_the_push_of_a_stuck_prop_in_words() -> None:
    speeds = (0, 0, 0, 0, 20, 0)
    assert stuck_push(speeds, [5, 6], Calibration()) == (
        "prop 5 is stuck at 20 units: a constant push of yaw +0.061 rad/s, sway +0.020 m/s"
    )
    assert stuck_push((0, 0, 0, 0, 0, 0), [5, 6], Calibration()) is None  # DEAD, or stuck at 0
    assert stuck_push((30, 0, 0, 0, 0, 0), [5], Calibration()) is None  # prop 1 is healthy


def test_the_partner_held_at_the_stuck_speed_leaves_a_translation_alone() -> None:
    hold = hold_against((0, 0, 0, 0, 4, 0), YAW_PAIR_5_FAILED, Calibration())
    assert isinstance(hold, HoldAgainst)
    assert hold.held == {6: 4} and hold.stuck == {5: 4}
    # a pair's rotation is the difference of its props' speeds, its translation their sum:
    # (4 + 4) / (2 * 500 units per m/s) = 8 mm/s of sway, and no yaw
    assert hold.left == pytest.approx((0, 0, 0, 0, 0.008, 0))
    assert hold.speeds() == (0, 0, 0, 0, 0, 4) and hold.resting() == (0, 0, 0, 0, 4, 4)
    assert hold.held_mask() == 1 << 5
    assert hold.line() == (
        "prop 5 is stuck at 4 units: prop 6 held at 4 units against prop 5's yaw; left, a "
        "constant push of sway +0.008 m/s"
    )
    # the roll pair's prop 1 stuck in reverse: prop 2 held in reverse, heave left
    roll = hold_against((-7, 0, 0, 0, 0, 0), 0b111110, Calibration())
    assert isinstance(roll, HoldAgainst) and roll.held == {2: -7}
    assert roll.left == pytest.approx((0, 0, 0, 0, 0, -0.014))
    # both props of a pair stuck at one speed: their rotation cancels already
    both = hold_against((0, 0, 0, 0, 5, 5), 0b001111, Calibration())
    assert isinstance(both, HoldAgainst) and both.held == {}
    assert both.left == pytest.approx((0, 0, 0, 0, 0.010, 0))
    # ... at two speeds, or one stuck and its partner dead: nothing cancels it
    apart = hold_against((0, 0, 0, 0, 5, 0), 0b001111, Calibration())
    assert isinstance(apart, str) and "nothing cancels its yaw +0.015 rad/s" in apart
    assert hold_against((0, 0, 0, 0, 0, 0), 0b001111, Calibration()) is None  # DEAD, DEAD


@pytest.mark.asyncio
async def test_park_stuck_parks_flying_against_what_the_stuck_prop_leaves(tmp_path) -> None:
    """The bundled park-stuck: prop 5 sticks at 4 units a third of the way in; the issue's
    goal is the target within 2 mm and 0.5 degree, on the emulator's ground truth."""
    summary = await run_session("park-stuck", tmp_path)
    assert summary["passed"], summary["checks"]
    records = truth(summary)
    # where the vehicle was when the final POSE measured it (after that the session ends,
    # the props are zeroed and disarmed, and the stuck prop carries it off)
    (final,) = [r for r in records if abs(r["t"] - summary["final"]["pose_time_s"]) < 1e-9]
    p, q = np.array(final["p"]), final["q"]
    assert np.linalg.norm(p - [0, 0.05, 0]) * 1000 <= 2.0
    w, x, y, z = q
    assert np.degrees(Rotation.from_quat([x, y, z, w]).magnitude()) <= 0.5
    # from the switch on prop 5 spins at 4 whatever it is told, and prop 6 is held at 4
    # whenever no plan asks otherwise: at rest, both read 4
    (switch,) = summary["switches"]
    after = [r for r in records if switch["time_s"] + 2.0 < r["t"] <= final["t"]]
    assert all(r["speeds"][4] == 4.0 for r in after)
    resting = [r for r in after if r["cmd"][:4] == [0, 0, 0, 0]]
    assert resting and all(r["cmd"][5] == 4 for r in resting)
    assert summary["verdict"]["verdict"] == "feasible"
    # made again with the water measured: still water (within its estimate's error), and
    # the 8 mm/s of sway the stuck prop leaves
    assert summary["verdict"]["push"]["sway"] == pytest.approx(0.008, abs=1e-4)
    assert summary["verdict"]["push"]["yaw"] == 0
    # the estimate is the water's alone: still water, though the vehicle drifted at rest
    assert summary["final"]["current_mm_s"] == [0.0, 0.0, 0.0]


@pytest.mark.asyncio
async def test_a_push_of_16_mm_s_is_landed_on_without_a_correction(tmp_path) -> None:
    """park-stuck with prop 5 stuck at 8 units: 16 mm/s of sway, 91 % of the bracket's
    reach. The plan carries the push over its own forecast (the props' delay, the flight,
    their settling) and the aim the rest, to the POSE that measures the landing: the leg
    lands within Level 1's 0.5 mm, and no correction is flown (counted twice, the push
    over the props' delay put every correction 0.95 mm upstream, out of corrections)."""
    session = load(SESSIONS / "park-stuck.toml", [("fault[1].value", 8)])
    summary = (await SessionRunner(session, None, tmp_path).run()).summary()  # lockstep
    assert summary["passed"] and summary["corrections"] == 0, summary["level1_stops"]
    (final,) = [r for r in truth(summary) if abs(r["t"] - summary["final"]["pose_time_s"]) < 1e-9]
    assert np.linalg.norm(np.array(final["p"]) - [0, 0.05, 0]) * 1000 <= 0.1
    assert summary["final"]["position_error_mm"] <= 0.1


@pytest.mark.asyncio
async def test_a_prop_stuck_faster_than_the_props_left_reach_is_infeasible(tmp_path) -> None:
    """Stuck at 20 units, prop 5 and prop 6 held against it leave 40 mm/s of sway: more than
    the 17.5 mm/s the props left reach through the bracket of roll and heave."""
    session = load(SESSIONS / "park-yaw-failure.toml")
    session = replace(session, faults=(Fault(5.33, 5, FaultKind.STUCK, 20),))
    result = (await SessionRunner(session, None, tmp_path).run()).summary()  # lockstep
    assert result["ended"] == "infeasible" and not result["passed"]
    assert result["verdict"]["reason"] == (
        "after prop 5 failed: the push's sway 40.0 mm/s is above the 17.5 mm/s the props "
        "left reach in sway (brackets of roll and heave)"
    )
    assert len(result["plans"]) == 1


@pytest.mark.asyncio
async def test_a_verdict_made_before_the_water_was_measured_is_made_again(tmp_path) -> None:
    """Prop 4 sticks at 6 units before any still spell: the verdict at the switch counts
    the 12 mm/s of surge its partner leaves, below the 17.5 mm/s the brackets of yaw and
    sway reach, and no current. The first hold measures 17 mm/s more along surge: the
    verdict, made again, is infeasible, and the run ends within 5 s of the switch."""

    def edit(session):
        return replace(
            session,
            faults=(Fault(5.33, 4, FaultKind.STUCK, 6),),
            current_asked_mm_s=(17.0, 0.0, 0.0),
        )

    session = edit(load(SESSIONS / "park-stuck.toml"))
    result = (await SessionRunner(session, None, tmp_path).run()).summary()  # lockstep
    assert result["ended"] == "infeasible" and not result["passed"]
    reason = result["verdict"]["reason"]
    assert reason.startswith("with the water measured: the current's and the push's surge 29")
    assert reason.endswith("the props left reach in surge (brackets of yaw and sway)")
    (switch,) = result["switches"]
    assert result["vehicle"]["vehicle_time_s"] <= switch["time_s"] + 5.0 + 1.0  # + disarming
    assert len(result["plans"]) == 1  # nothing was flown after the switch


@pytest.mark.asyncio
async def test_a_run_the_water_forbids_ends_within_5_s_of_its_switch(tmp_path) -> None:
    """level2-robustness's run 7: props 3 and 4 stick at -3 units a second in, in 16.8 mm/s
    of water. The props spin down, the stuck pair is told apart, and the hold that follows
    measures water that with the pair's push is 21 mm/s of surge, against the 17.5 the
    brackets of yaw and sway reach. The verdict is looked at each half second of the hold,
    and ends the run 4.8 s after the switch; made at the hold's end, it came 5.3 s after,
    past the issue's 5 s."""
    robustness = load_campaign(bundled("campaigns")["level2-robustness"])
    run = robustness.runs[7]
    assert dict(run.values)["fault[1].kind"] == "STUCK"
    session = load(robustness.base, overrides=run.values)
    result = (await SessionRunner(session, None, tmp_path, seed=run.seed).run()).summary()
    assert result["ended"] == "infeasible", result["error"]
    assert "the current's and the push's surge 21" in result["verdict"]["reason"]
    (switch,) = result["switches"]
    finishing = next(p["t"] for p in result["phases"] if p["phase"] == "finishing")
    assert finishing - switch["time_s"] <= 5.0, (finishing, switch)
