"""The feasibility verdict on constructed cases: physics alone decides whether the props
left can hold the vehicle against the current and a known push (docs/station.md,
"Feasibility"), and a session physics forbids ends at the switch, said in numbers."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import protocol as p
from protocol.vehicle import Calibration
from station.planning.feasibility import reaches, verdict
from tests.session_helpers import ROOT, park_yaw_failure_in

YAW_PAIR_DEAD = p.ALL_PROPS_OK & ~0b110000
CAL = Calibration()
LAG = 0.3
SWAY_REACH_MM_S = 17.5  # docs/station.md: sway by roll and heave, the yaw pair dead
YAW_REACH_DEG_S = 2.94


def _yawed(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_the_reach_the_docs_state() -> None:
    by_axis = {r.axis: r for r in reaches(YAW_PAIR_DEAD, CAL, LAG)}
    assert by_axis["sway"].how == "brackets of roll and heave"
    assert round(1000 * by_axis["sway"].top, 1) == SWAY_REACH_MM_S
    assert by_axis["yaw"].how == "brackets of roll and pitch"
    assert round(math.degrees(by_axis["yaw"].top), 2) == YAW_REACH_DEG_S
    assert by_axis["surge"].how == "direct" and by_axis["surge"].top == pytest.approx(0.254)


def test_a_current_just_under_and_just_over_the_reach_in_a_bracket_direction() -> None:
    top = reaches(YAW_PAIR_DEAD, CAL, LAG)[4].top
    under = verdict(YAW_PAIR_DEAD, CAL, LAG, np.array([0.0, 0.99 * top, 0.0]))
    over = verdict(YAW_PAIR_DEAD, CAL, LAG, np.array([0.0, 1.01 * top, 0.0]), what="after x")
    assert under.feasible and under.reason is None
    assert not over.feasible
    assert over.reason == (
        f"after x: the current's sway {1000 * 1.01 * top:.1f} mm/s is above the "
        f"{SWAY_REACH_MM_S} mm/s the props left reach in sway (brackets of roll and heave)"
    )


def test_the_current_is_seen_from_the_attitude_the_vehicle_holds() -> None:
    east = np.array([0.030, 0.0, 0.0])  # along world x: surge at heading 0, sway at 90
    assert verdict(YAW_PAIR_DEAD, CAL, LAG, east, attitude=_yawed(0.0)).feasible
    turned = verdict(YAW_PAIR_DEAD, CAL, LAG, east, attitude=_yawed(90.0))
    assert not turned.feasible and "sway 30.0 mm/s" in (turned.reason or "")


def test_a_current_within_its_uncertainty_of_the_reach_is_feasible() -> None:
    current = np.array([0.0, 0.018, 0.0])
    sure = verdict(YAW_PAIR_DEAD, CAL, LAG, current, np.array([0.0, 1e-5, 0.0]))
    unsure = verdict(YAW_PAIR_DEAD, CAL, LAG, current, np.array([0.0, 0.0005, 0.0]))
    assert not sure.feasible
    assert unsure.feasible  # 18.0 - 2 x 0.5 mm/s is within the 17.5 mm/s reach
    wide = verdict(
        YAW_PAIR_DEAD, CAL, LAG, np.array([0.0, 0.020, 0.0]), np.array([0.0, 0.0005, 0.0])
    )
    assert not wide.feasible and "sway 20.0 mm/s (+- 0.5 mm/s)" in (wide.reason or "")


def test_a_known_push_counts_like_the_current() -> None:
    stuck = np.array(CAL.twist_from_speeds([0, 0, 0, 0, 20, 20]))  # sway 20 mm/s, no yaw
    v = verdict(YAW_PAIR_DEAD, CAL, LAG, known_push=stuck)
    assert not v.feasible and "the push's sway 40.0 mm/s" in (v.reason or "")
    small = np.array(CAL.twist_from_speeds([0, 0, 0, 0, 4, 4]))
    assert verdict(YAW_PAIR_DEAD, CAL, LAG, known_push=small).feasible


def test_props_left_that_are_not_controllable_are_infeasible_whatever_the_current() -> None:
    v = verdict(p.ALL_PROPS_OK & ~0b111100, CAL, LAG, what="after props 3 to 6 failed")
    assert not v.feasible and not v.controllable
    assert "rank 3 and never reaches pitch, yaw, surge" in (v.reason or "")


def test_with_every_prop_the_direct_reach_decides() -> None:
    assert verdict(p.ALL_PROPS_OK, CAL, LAG, np.array([0.2, 0.0, 0.0])).feasible
    v = verdict(p.ALL_PROPS_OK, CAL, LAG, np.array([0.26, 0.0, 0.0]))
    assert not v.feasible and "surge 260.0 mm/s is above the 254.0 mm/s" in (v.reason or "")


def test_a_session_physics_forbids_ends_at_the_switch_with_its_reason(tmp_path) -> None:
    run, summary = park_yaw_failure_in(tmp_path, "[0, 25, 0]")
    assert run.returncode == 4, run.stdout + run.stderr
    assert summary["ended"] == "infeasible" and not summary["passed"]
    assert summary["verdict"]["verdict"] == "infeasible"
    reason = summary["verdict"]["reason"]
    assert (
        "the current's sway 25.0 mm/s is above the 17.5 mm/s the props left reach in sway" in reason
    )
    assert "session park-yaw-failure: INFEASIBLE" in run.stdout
    (switch,) = summary["switches"]
    assert summary["clock"]["vehicle_s"] - switch["time_s"] < 5.0 + 1.0  # and the closing


def test_a_session_physics_allows_keeps_flying_with_its_verdict(tmp_path) -> None:
    """5 mm/s of sway is within the reach: whether this station then parks (today it does not
    always: issue 26) is its own doing, not physics', and the run is not called infeasible."""
    run, summary = park_yaw_failure_in(tmp_path, "[0, 5, 0]")
    assert run.returncode in (0, 1), run.stdout + run.stderr
    assert summary["ended"] != "infeasible"
    assert summary["verdict"]["verdict"] == "feasible"
    assert summary["verdict"]["reach"]["sway"]["how"] == "brackets of roll and heave"


def test_the_pitch_pair_lost_from_example_a_is_flown_on_the_props_own_authority(tmp_path) -> None:
    """park-yaw-failure with the pitch pair failing instead: what is left of Example (a),
    {A1, A3}, is not controllable, but the roll and yaw pairs push {A1, A3, A5, A6}: Level 2
    flies that (it used to stop), and the vehicle parks within the session's 2 mm."""
    run = subprocess.run(
        [sys.executable, "-m", "station", "run", "park-yaw-failure", "--set",
         "fault[1].props=[3,4]", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    (folder,) = tmp_path.iterdir()
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["switches"][0]["new"] == "{A1, A3, A5, A6}"
    assert summary["final"]["position_error_mm"] < 2.0
    assert "the session's authority {A1, A3} is not controllable" in run.stdout
