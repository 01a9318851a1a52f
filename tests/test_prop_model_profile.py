"""The station's prop model prop by prop (a vehicle profile): it agrees with the one-lag
model where the props are alike, it predicts what a lopsided vehicle does to a script
streamed as it is, and a session file reads its profile or says in one line why not."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from protocol.vehicle import Calibration
from station.planning.actuators import PropModel
from station.planning.planner import plan
from station.planning.prop_specs import PropSpec, VehicleProfile
from station.session.spec.config import SessionError, loads

EXPERIMENT = plan("experiment", (0, 0, math.pi, 0, 0, 0), 58.0, 0.4, 6.25, ignore_limits=True)


def _yaw_deg(props: PropModel, compensate: bool) -> float:
    cmds = props.commands(EXPERIMENT.script, EXPERIMENT.authority, 50.0, Calibration(), compensate)
    pred = props.predicted_gamma(cmds, 50.0, Calibration(), settle_s=props.settle_s)
    return math.degrees(float(pred[2]))


def test_props_alike_prop_by_prop_predict_what_the_one_lag_model_does() -> None:
    """A hair of difference between the two ways sends the model down its prop-by-prop
    path: it must land where the one-lag model (an exact filter) does."""
    alike = tuple(PropSpec(0.1, 0.3, 0.3 + 1e-9) for _ in range(6))
    for compensate in (False, True):
        one = _yaw_deg(PropModel(0.3, 0.1), compensate)
        each = _yaw_deg(PropModel(0.3, 0.1, alike), compensate)
        assert each == pytest.approx(one, abs=0.05)


def test_weak_reverse_props_cost_the_uncompensated_experiment_its_yaw() -> None:
    """Half the thrust in reverse on the roll and pitch props: the paper's script, streamed
    as it is, yaws about 94 degrees; compensated through the props as they are, 164 as on
    an even vehicle (what is left is the script's own first-order shortfall)."""
    weak = tuple(PropSpec(gain_reverse=0.5 if i < 4 else 1.0) for i in range(6))
    lopsided = PropModel(0.3, 0.1, weak)
    assert _yaw_deg(lopsided, compensate=False) == pytest.approx(94.0, abs=2.0)
    assert _yaw_deg(lopsided, compensate=True) == pytest.approx(
        _yaw_deg(PropModel(0.3, 0.1), compensate=True), abs=0.5
    )


def test_the_curve_and_its_inverse_agree() -> None:
    spec = PropSpec(deadband=4, gain_forward=1.2, gain_reverse=0.6, saturation=110)
    speeds = np.array([-60.0, -5.0, 0.0, 3.0, 80.0])
    assert spec.speed_of(spec.command_for(speeds)) == pytest.approx(speeds, abs=1e-9)


PROFILE = """
[prop.1]
delay = 0.12
lag_forward = 0.3
lag_reverse = 0.4
gain_forward = 1.0
gain_reverse = 0.7
deadband = 2
"""


def _session(tmp_path: Path, vehicle: str) -> str:
    return f"""
name = "t"
authority = "A1,A2"
[vehicle]
{vehicle}
[[maneuver]]
script = "experiment"
gamma = [0, 0, 3.141592653589793, 0, 0, 0]
tf = 58
eps = 0.4
M = 6.25
"""


def test_a_session_reads_its_profile_beside_it(tmp_path: Path) -> None:
    text = PROFILE + "".join(f"\n[prop.{n}]\ndelay = 0.1\n" for n in range(2, 7))
    (tmp_path / "vehicle.toml").write_text(text)
    session = loads(_session(tmp_path, 'profile = "vehicle.toml"'), tmp_path / "s.toml")
    assert isinstance(session.profile, VehicleProfile)
    assert session.profile.props[0] == PropSpec(0.12, 0.3, 0.4, 1.0, 0.7, 2.0)
    assert PropModel.from_profile(session.profile).settle_s == pytest.approx(0.12 + 5 * 0.4)


@pytest.mark.parametrize(
    ("vehicle", "profile", "message"),
    [
        ('profile = "nowhere.toml"', None, r"vehicle\.profile: cannot read .*nowhere\.toml"),
        ('profile = "v.toml"', "[prop.1]\ndelay = 1\n", r"vehicle\.profile: .*prop\.2: missing"),
        ('profile = "v.toml"', PROFILE.replace("deadband", "deadzone"), "prop.1.deadzone: not a"),
        ('profile = "v.toml"\nidentify = true', PROFILE, "give profile or identify"),
    ],
)
def test_a_bad_profile_is_one_line_naming_it(tmp_path, vehicle, profile, message) -> None:
    if profile is not None:
        (tmp_path / "v.toml").write_text(profile)
    with pytest.raises(SessionError, match=message):
        loads(_session(tmp_path, vehicle), tmp_path / "s.toml")


def test_the_session_keeps_its_profiles_found_from_anywhere(tmp_path: Path) -> None:
    """The folder's session.toml is written from the tables: both profiles' paths resolved."""
    text = PROFILE + "".join(f"\n[prop.{n}]\ndelay = 0.1\n" for n in range(2, 7))
    (tmp_path / "vehicle.toml").write_text(text)
    body = _session(tmp_path, 'profile = "vehicle.toml"') + '[sim]\nprop_profile = "vehicle.toml"\n'
    session = loads(body, tmp_path / "s.toml")
    resolved = str((tmp_path / "vehicle.toml").resolve())
    assert session.tables["vehicle"]["profile"] == resolved
    assert session.tables["sim"]["prop_profile"] == resolved
    assert session.sim_args[-2:] == ("--prop-profile", resolved)
    with pytest.raises(SessionError, match=r"--prop-profile is set by sim\.prop_profile too"):
        loads(
            body.replace("[sim]\n", '[sim]\nargs = ["--prop-profile", "x"]\n'), tmp_path / "s.toml"
        )
