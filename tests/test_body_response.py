"""The station's model of a body in water (station/planning/body_response.py): its inverse
and its forecast agree, its forecast follows the emulator's body, the bundled response is
the bundled body's, and a session told it flies the body closer than one that is not."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.body import GRAVITY_M_S2, BodyModel, WaterBody
from protocol.vehicle import ROTATION_AXIS, TRANSLATION_AXIS
from station.planning import se3
from station.planning.actuators import BODY_SUBSTEPS, PropModel, predicted_miss
from station.planning.body_response import BodyResponse, BodyResponseError, attitudes_up
from station.planning.commands import stretch
from station.planning.planner import plan
from station.planning.prop_specs import VehicleProfile, VehicleProfileError

TICK_S = 0.02
RATE_HZ = 50.0


def response_of(body: BodyModel) -> BodyResponse:
    """What a body file says, in the station's terms (docs/station.md, "On a body in
    water"): each axis's mass and the water it carries over its quadratic drag, ..."""
    m = body.mass_matrix()  # Fossen's order: b1, b2, b3, then about them
    dq, dl = body.quadratic_damping, body.linear_damping
    fossen = [3, 4, 5, 0, 1, 2]  # the station's order, in Fossen's indices
    length = tuple(m[j][j] / dq[j] for j in fossen)
    linear = tuple(dl[j] / dq[j] for j in fossen)
    mzg = body.mass_kg * body.cg_below_cb_m
    prop = body.props[0]  # the spec's mounts: every pair's reaction over its arm the same
    arm = math.sqrt(sum(c * c for c in prop.position_m))
    kappa = prop.reaction / prop.thrust_forward / arm
    return BodyResponse(
        length,  # type: ignore[arg-type]
        linear,  # type: ignore[arg-type]
        body.mass_kg * GRAVITY_M_S2 * body.cg_below_cb_m / dq[3],
        (-mzg / dq[4], -mzg / dq[0]),
        (kappa, kappa, kappa),
    )


SCAMP = BodyModel.load("scamp")
SCAMP_RESPONSE = response_of(SCAMP)


def _bundled_response() -> Path:
    return Path(str(resources.files("station") / "bundled" / "vehicles" / "scamp-response.toml"))


def test_the_bundled_response_is_the_bundled_bodys() -> None:
    """station/bundled/vehicles/scamp-response.toml holds the scamp body's figures as the
    station reads them, to 4 significant figures."""
    told = BodyResponse.load(_bundled_response())
    for name in ("inertia_length", "linear", "swing", "reaction"):
        np.testing.assert_allclose(
            getattr(told, name), getattr(SCAMP_RESPONSE, name), rtol=2e-4, atol=1e-9
        )
    assert told.righting == pytest.approx(SCAMP_RESPONSE.righting, rel=2e-4)


def _smooth_twist(seconds: float = 40.0, dt: float = 0.005) -> np.ndarray:
    """A twist that starts and ends at rest: yaw, surge and roll sinusoids under a window."""
    t = (np.arange(round(seconds / dt)) + 0.5) * dt
    w, env = 2 * np.pi / seconds, np.sin(np.pi * t / seconds) ** 2
    twist = np.zeros((len(t), 6))
    twist[:, 2] = 0.1 * env * np.sin(3 * w * t)
    twist[:, 3] = 0.1 * env * np.cos(3 * w * t)
    twist[:, 0] = 0.05 * env * np.sin(2 * w * t)
    return twist


def test_the_inverse_and_the_forecast_agree() -> None:
    """The prop speeds `speeds_for` asks for a twist, flown through `twists`, give that
    twist back within 0.1 % of its peak on every axis (Heun's step at 5 ms)."""
    dt = 0.005
    twist = _smooth_twist(dt=dt)
    rate = np.gradient(twist, dt, axis=0)
    speeds = SCAMP_RESPONSE.speeds_for(twist, rate, attitudes_up(twist, dt))
    back = SCAMP_RESPONSE.twists(speeds, dt)
    peak = np.abs(twist).max()
    assert np.abs(back - twist).max() < 1e-3 * peak


def test_the_drive_is_the_square_law_of_the_calibration() -> None:
    """A pair run together at n holds n/500 m/s, opposed n/163 rad/s, at steady state: the
    drive of such speeds is that speed squared, and its inverse gives the speeds back."""
    speeds = np.array([[100.0, 100.0, 60.0, -60.0, 0.0, 0.0]])
    q = BodyResponse((1.0,) * 6).drive(speeds)
    assert q[0, 3 + TRANSLATION_AXIS[0]] == pytest.approx((100 / 500) ** 2)
    assert q[0, ROTATION_AXIS[1]] == pytest.approx((60 / 163) ** 2)
    back = SCAMP_RESPONSE.speeds_of_drive(SCAMP_RESPONSE.drive(speeds))
    np.testing.assert_allclose(back, speeds, atol=1e-6)


def test_the_forecast_follows_the_emulators_body() -> None:
    """The commands the station plans for park on the scamp body, through the props' lag,
    then the station's forecast on one side and the emulator's WaterBody on the other (each
    tick's mean prop speeds): the body's speeds agree within 1.5 % of the peak speed of
    their kind (rotation, translation) all the way, and the end pose within 1 mm and 0.05
    degree."""
    props = PropModel(0.3, 0.1, None, SCAMP_RESPONSE)
    leg = plan("park-a", (0, 0, 0, 0, 0.05, 0), 16, 0.05, 7, ignore_limits=True)
    script = stretch(leg.script, 4.5)
    commands = props.commands(script, leg.authority, RATE_HZ)
    assert commands.min() >= -128 and commands.max() <= 127
    _, speeds = props.speeds(np.vstack([commands, np.zeros((100, 6))]), RATE_HZ, BODY_SUBSTEPS)
    dt = TICK_S / BODY_SUBSTEPS
    forecast = SCAMP_RESPONSE.twists(speeds, dt, substeps=BODY_SUBSTEPS)  # a twist a tick
    body = WaterBody(SCAMP)
    truth = []
    for tick in speeds.reshape(-1, BODY_SUBSTEPS, 6):
        body.step_props(tick.mean(axis=0).tolist(), TICK_S, (0.0, 0.0, 0.0))
        u, v, w, p, q, r = body.velocity
        truth.append((p, q, r, u, v, w))
    seen = np.array(truth)
    off = np.abs(forecast - seen).max(axis=0)
    assert off[:3].max() <= 0.015 * np.abs(seen[:, :3]).max(), off
    assert off[3:].max() <= 0.015 * np.abs(seen[:, 3:]).max(), off
    end = se3.gamma(se3.product(se3.exp(TICK_S * forecast)))
    w, x, y, z = body.attitude
    truth_pose = np.eye(4)
    truth_pose[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    truth_pose[:3, 3] = body.position
    miss = np.linalg.inv(truth_pose) @ se3.from_gamma(end)
    assert np.linalg.norm(miss[:3, 3]) < 1e-3
    assert math.degrees(np.linalg.norm(se3.log(miss)[:3])) < 0.05


def test_the_plan_keeps_the_bodys_impulse_and_fits_8_bits() -> None:
    """Park's leg planned for the scamp body: stretched to fit 8 bits (a body needs more
    thrust than the kinematics to start and stop each swing), predicted to land within
    0.1 mm, and its commands smooth (no command-to-command swing from end to end)."""
    from protocol.vehicle import Calibration
    from station.session.control.leg_planner import LegRequest, best_leg

    props = PropModel(0.3, 0.1, None, SCAMP_RESPONSE)
    leg = plan("park-a", (0, 0, 0, 0, 0.05, 0), 16, 0.05, 7, ignore_limits=True)
    request = LegRequest(
        candidates=((16.0, (0, 0, 0, 0, 0.05, 0)),), script="park-a", authority=leg.authority,
        props=props, rate_hz=RATE_HZ, calibration=Calibration(), compensate=True, eps=0.05,
        periods=7, refined=True, good_enough=0.0,
    )  # fmt: skip
    vp = best_leg(request)
    assert vp.script.t_f > 2 * 16
    assert vp.predicted_error < 1e-4
    assert np.abs(np.diff(vp.commands, axis=0)).mean() < 3
    # the kinematic plan of the same leg, flown on the body, is predicted far off
    kinematic = PropModel(0.3, 0.1).commands(leg.script, leg.authority, RATE_HZ)
    off = props.predicted_gamma(kinematic, RATE_HZ, settle_s=props.settle_s)
    assert predicted_miss(se3.from_gamma(np.array([0, 0, 0, 0, 0.05, 0])), off) > 0.02


@pytest.mark.parametrize(
    ("table", "says"),
    [
        ({}, "inertia_length: missing"),
        ({"inertia_length": [1, 1, 1]}, "inertia_length: must be six numbers"),
        ({"inertia_length": [1, 1, 1, 1, 1, 0]}, "inertia_length: each must be above 0"),
        ({"inertia_length": [1] * 6, "linear": [-1] * 6}, "linear: each must be 0..1000"),
        ({"inertia_length": [1] * 6, "righting": "strong"}, "righting: must be a number"),
        ({"inertia_length": [1] * 6, "reaction": [0.9] * 3}, "reaction: three numbers"),
        ({"inertia_length": [1] * 6, "mass": 3}, "mass: not a response key"),
    ],
)
def test_a_bad_response_is_one_sentence_naming_the_key(table: dict[str, object], says: str) -> None:
    with pytest.raises(BodyResponseError, match=says):
        BodyResponse.from_table(table)


def test_a_profile_carries_a_response_and_says_what_is_wrong_with_it(tmp_path: Path) -> None:
    props = "".join(f"[prop.{n}]\n" for n in range(1, 7))
    good = tmp_path / "vehicle.toml"
    good.write_text(props + "[response]\ninertia_length = [1, 1, 1, 2, 2, 2]\n")
    profile = VehicleProfile.load(good)
    assert profile.response is not None and profile.response.inertia_length[3] == 2.0
    assert PropModel.from_profile(profile).body == profile.response
    bad = tmp_path / "bad.toml"
    bad.write_text(props + "[response]\ninertia_length = [1, 1]\n")
    with pytest.raises(VehicleProfileError, match=r"response\.inertia_length: must be six"):
        VehicleProfile.load(bad)


def test_a_session_names_the_response_by_a_bodys_name_or_a_file(tmp_path: Path) -> None:
    """[vehicle] response = "scamp" is the bundled body's; a path is a file beside the
    session (kept resolved, as profile is); a missing or bad one is one line naming the
    key, before anything starts."""
    from station.session.spec.config import SessionError, load

    park = resources.files("station") / "bundled" / "sessions" / "park.toml"
    session_file = tmp_path / "park.toml"

    def with_response(value: str) -> Path:
        text = park.read_text().replace("[vehicle]", f'[vehicle]\nresponse = "{value}"', 1)
        session_file.write_text(text)
        return session_file

    assert load(with_response("scamp")).response == BodyResponse.load(_bundled_response())
    (tmp_path / "mine.toml").write_text("inertia_length = [2, 2, 2, 3, 3, 3]\n")
    assert load(with_response("mine.toml")).response == BodyResponse((2, 2, 2, 3, 3, 3))
    with pytest.raises(SessionError, match=r"vehicle.response: cannot read .*none.toml"):
        load(with_response("none.toml"))
    (tmp_path / "bad.toml").write_text("inertia_length = 3\n")
    with pytest.raises(SessionError, match=r"response\.inertia_length: must be six numbers"):
        load(with_response("bad.toml"))


def _park_on_the_body(response: str | None):  # type: ignore[no-untyped-def]
    """Park as bundled, on the scamp body (its own pendulum, none of --pendulum-tau's): told
    the body's response or not."""
    from dataclasses import replace

    def edit(session):  # type: ignore[no-untyped-def]
        told = BodyResponse.load(_bundled_response()) if response else None
        return replace(session, response=told, sim_args=("--body", "scamp"))

    return edit


@pytest.mark.asyncio
async def test_park_on_the_body_passes_when_the_station_is_told_its_response(
    tmp_path: Path,
) -> None:
    """docs/station.md's table, park on the scamp body: planned on the paper's kinematics it
    ends 47.6 mm and 11 degrees off (the body coasting after each flight reads as a current
    Level 1 holds still to measure; where it ends turns on where Level 1 runs out, and it
    was 23.1 mm when Level 1 measured each landing twice); planned for the body's response
    its leg is stretched to fit the 8 bits (73 s for 16) and the session passes, 0.31 mm and
    0.007 degree off."""
    from session_helpers import final_pose, run_session, truth

    kinematic = await run_session("park", tmp_path / "kinematic", edit=_park_on_the_body(None))
    told = await run_session("park", tmp_path / "told", edit=_park_on_the_body("scamp"))
    target = np.array([0.0, 0.05, 0.0])
    for summary, (low_mm, high_mm), (low_deg, high_deg), passed in (
        (kinematic, (30, 65), (8, 15), False),
        (told, (0.2, 0.5), (0.0, 0.05), True),
    ):
        position, attitude = final_pose(truth(summary))
        off_mm = 1e3 * float(np.linalg.norm(position - target))
        off_deg = math.degrees(math.acos(min(1.0, (np.trace(attitude) - 1) / 2)))
        assert low_mm <= off_mm <= high_mm, (summary["session"], off_mm)
        assert low_deg <= off_deg <= high_deg, (summary["session"], off_deg)
        assert summary["passed"] is passed
    assert 70 < told["plans"][0]["t_f"] < 75


def test_identify_measures_the_bodys_response_and_finds_none_on_the_kinematics() -> None:
    """`scamp-station identify` on the scamp body fits its response to the Figure-11 POSEs:
    the inertia lengths within 1 %, roll and pitch's linear drag within 5 %, the righting
    and the pairs' reactions within 1 %, the swing on pitch within 2 % (docs/station.md;
    the swing on surge the experiments barely see, and it is not held); the profile carries
    it, and its Figure-11 lines (not at steady state on a body) are not flagged. On the
    paper's kinematic vehicle, its props ideal or each its own, the kinematics follow the
    translations within 2 mm RMS: no body is fitted, and no [response]."""
    import asyncio

    from station.identify.identification import identify
    from station.runtime.lockstep import lockstep_loop_factory

    with asyncio.Runner(loop_factory=lockstep_loop_factory) as runner:
        body = runner.run(identify(None, ["--body", "scamp"]))
        kinematic = runner.run(identify(None, []))
        asymmetric = runner.run(
            identify(
                None, ["--prop-profile", str(_bundled_response().with_name("asymmetric.toml"))]
            )
        )
    assert body.response is not None and body.response.is_body
    got, true = body.response.response, SCAMP_RESPONSE
    np.testing.assert_allclose(got.inertia_length, true.inertia_length, rtol=0.01)
    np.testing.assert_allclose(got.linear[:2], true.linear[:2], rtol=0.05)
    assert got.righting == pytest.approx(true.righting, rel=0.01)
    np.testing.assert_allclose(got.reaction, true.reaction, rtol=0.01)
    assert got.swing[0] == pytest.approx(true.swing[0], rel=0.02)
    assert body.flagged() == []
    profile = VehicleProfile.from_tables(body.tables(), "identified")
    assert profile.response is not None  # as written: six digits
    np.testing.assert_allclose(profile.response.inertia_length, got.inertia_length, atol=1e-6)
    for vehicle in (kinematic, asymmetric):
        assert vehicle.response is None
        assert "response" not in vehicle.tables()
        assert VehicleProfile.from_tables(vehicle.tables(), "identified").response is None
        assert "it answers as the paper's kinematics" in vehicle.lines()[-1]
