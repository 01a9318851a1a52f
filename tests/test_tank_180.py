"""The tank experiment flown to 180 degrees (sessions/tank-experiment-180.toml): on vehicles
the station knows nothing of beforehand, identified first, in both directions, then Level 1
correcting the attitude with the same two pairs. Asserted on the emulator's ground truth:
yaw 180 +- 0.5 degrees, roll and pitch within 0.5 (the issue's goal), and the attitude
within Level 1's own 0.1-degree tolerance."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from station.session.spec.config import Session
from tests.session_helpers import run_session, truth

ROOT = Path(__file__).resolve().parent.parent
ASYMMETRIC = ROOT / "station" / "bundled" / "vehicles" / "asymmetric.toml"
VEHICLES = {
    "default": (),
    "no lag, no delay": ("--lag", "0", "--delay", "0"),
    "lag 0.6 s, delay 0.2 s": ("--lag", "0.6", "--delay", "0.2"),
    "asymmetric props": ("--prop-profile", str(ASYMMETRIC)),
}


def _direction(sign: int):
    def edit(session: Session) -> Session:
        (m,) = session.maneuvers
        return replace(session, maneuvers=(replace(m, gamma=(0, 0, sign * math.pi, 0, 0, 0)),))

    return edit


def _rotation(q: list[float]) -> Rotation:
    w, x, y, z = q
    return Rotation.from_quat([x, y, z, w])


pytestmark = pytest.mark.asyncio


@pytest.mark.parametrize("sign", [1, -1], ids=["+180", "-180"])
@pytest.mark.parametrize("vehicle", sorted(VEHICLES))
async def test_the_tank_experiment_yaws_180_degrees_on_a_vehicle_it_identified(
    vehicle: str, sign: int, tmp_path: Path
) -> None:
    summary = await run_session(
        "tank-experiment-180", tmp_path, VEHICLES[vehicle], edit=_direction(sign)
    )
    assert summary["prop_model"]["source"] == "identified by the session"
    assert (Path(summary["folder"]) / "vehicle.toml").exists()
    records = truth(summary)
    net = _rotation(records[0]["q"]).inv() * _rotation(records[-1]["q"])
    roll, pitch, yaw = net.as_euler("XYZ", degrees=True)
    assert abs(abs(yaw) - 180) <= 0.5, (roll, pitch, yaw)
    assert abs(roll) <= 0.5 and abs(pitch) <= 0.5, (roll, pitch, yaw)
    # the rotation as a whole: within 0.5 degree of a half turn about the body's b3
    target = Rotation.from_euler("z", sign * 180, degrees=True)
    off_deg = np.degrees((target.inv() * net).magnitude())
    assert off_deg <= 0.5
    # Level 1 corrected the attitude to its tolerance, with no stop short of it
    assert summary["level1_stops"] == [] and off_deg <= 0.1, (off_deg, summary["level1_stops"])
    assert summary["passed"], summary["checks"]
