"""A prop that fails STUCK at a speed other than 0 keeps pushing the vehicle; no drift-free
motion script can be planned around that, so the session stops at the Level 2 switch and
says what the prop pushes, instead of flying scripts the push carries off course."""

from dataclasses import replace

import pytest

from protocol import FaultKind
from protocol.vehicle import Calibration
from station.session.control.stuck import stuck_push
from station.session.runner import SessionRunner
from station.session.spec.config import Fault, load
from tests.session_helpers import SESSIONS


def test_the_push_of_a_stuck_prop_in_words() -> None:
    speeds = (0, 0, 0, 0, 20, 0)
    assert stuck_push(speeds, [5, 6], Calibration()) == (
        "prop 5 is stuck at 20 units: a constant push of yaw +0.061 rad/s, sway +0.020 m/s"
    )
    assert stuck_push((0, 0, 0, 0, 0, 0), [5, 6], Calibration()) is None  # DEAD, or stuck at 0
    assert stuck_push((30, 0, 0, 0, 0, 0), [5], Calibration()) is None  # prop 1 is healthy


@pytest.mark.asyncio
async def test_a_prop_stuck_spinning_stops_the_session_at_the_switch(tmp_path) -> None:
    """Stuck at 10 units, prop 5 pushes 1.76 deg/s of yaw, within what the props left reach
    (3.08 deg/s: prop 6 alone, its sway cancelled by brackets): physics allows the run, but
    no drift-free script of this station's can be planned around the push, so it stops."""
    session = load(SESSIONS / "park-yaw-failure.toml")
    session = replace(session, faults=(Fault(5.33, 5, FaultKind.STUCK, 10),))
    result = (await SessionRunner(session, None, tmp_path).run()).summary()  # lockstep
    assert not result["ok"] and not result["passed"]
    assert result["error"].startswith("prop 5 is stuck at 10 units: a constant push of yaw")
    assert "session stopped" in result["error"]
    assert result["ended"] == "stopped" and result["verdict"]["verdict"] == "feasible"
    assert len(result["switches"]) == 1
    assert len(result["plans"]) == 1  # nothing was planned after the switch


@pytest.mark.asyncio
async def test_a_prop_stuck_faster_than_the_props_left_reach_is_infeasible(tmp_path) -> None:
    """Stuck at 20 units, prop 5 pushes 3.52 deg/s of yaw: more than the props left reach."""
    session = load(SESSIONS / "park-yaw-failure.toml")
    session = replace(session, faults=(Fault(5.33, 5, FaultKind.STUCK, 20),))
    result = (await SessionRunner(session, None, tmp_path).run()).summary()  # lockstep
    assert result["ended"] == "infeasible" and not result["passed"]
    assert result["verdict"]["reason"] == (
        "after prop 5 failed: the push's yaw 3.52 deg/s is above the 3.08 deg/s the props "
        "left reach in yaw (prop 6 alone, its sway cancelled by brackets)"
    )
    assert len(result["plans"]) == 1
