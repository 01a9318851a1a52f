"""The vehicle as a body in water (scamp-sim --body): what its integration keeps, what the
bundled SCAMP body does at steady state, and how a user reaches it."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from importlib import resources

import pytest
import serial

import protocol as p
from firmware_sim import Emulator, EmulatorConfig
from firmware_sim.body import BodyError, BodyModel, WaterBody
from firmware_sim.kinematics import rotate
from protocol.vehicle import Calibration
from station.runtime.ports import register_port_handlers

TICK_S = 0.02

FREE = {  # a body with nothing acting on it: no damping, no pendulum, anisotropic masses
    "mass_kg": 50.0,
    "inertia_kg_m2": [2.0, 3.0, 4.0],
    "added_mass": [10, 20, 30, 0.5, 1.0, 1.5],
    "linear_damping": [0] * 6,
    "quadratic_damping": [0] * 6,
    "cg_below_cb_m": 0.0,
    "prop_arm_m": 0.3,
    "thrust_coefficient": 1e-4,
}


def _impulse(body: WaterBody) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The body's and its added water's linear and angular impulse, world frame (about the
    world origin): what no force and no torque keep."""
    m = body.model.mass_matrix()
    nu = body.velocity
    lin = tuple(sum(m[i][j] * nu[j] for j in range(6)) for i in range(3))
    ang = tuple(sum(m[3 + i][j] * nu[j] for j in range(6)) for i in range(3))
    big_p = rotate(body.attitude, (lin[0], lin[1], lin[2]))
    big_l = rotate(body.attitude, (ang[0], ang[1], ang[2]))
    x, y, z = body.position
    return big_p, (
        big_l[0] + y * big_p[2] - z * big_p[1],
        big_l[1] + z * big_p[0] - x * big_p[2],
        big_l[2] + x * big_p[1] - y * big_p[0],
    )


def _drift(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) / math.sqrt(sum(x * x for x in a))


def test_with_no_forces_energy_and_momentum_are_kept_over_1000_s() -> None:
    """Tumbling and drifting for 1,000 s at the firmware's tick: the energy within 1e-8, the
    linear impulse within 1e-7 and the angular impulse within 1e-5 of where they started
    (relative); halving the step cuts the angular drift at least 12-fold (fourth order)."""
    drifts = []
    for dt in (TICK_S, TICK_S / 2):
        body = WaterBody(BodyModel.from_tables(FREE, "free"))
        body.velocity = (0.1, -0.05, 0.02, 0.3, -0.2, 0.5)
        energy, (lin, ang) = body.energy(), _impulse(body)
        for _ in range(round(1000 / dt)):
            body.step_props([0.0] * 6, dt, (0.0, 0.0, 0.0))
        lin1, ang1 = _impulse(body)
        drifts.append((abs(body.energy() - energy) / energy, _drift(lin, lin1), _drift(ang, ang1)))
    (e, lin_d, ang_d), (_, _, ang_half) = drifts
    assert e < 1e-8 and lin_d < 1e-7 and ang_d < 1e-5, drifts
    assert ang_d / ang_half >= 12, drifts
    w, x, y, z = body.attitude
    assert abs(w * w + x * x + y * y + z * z - 1.0) < 1e-12  # on the group


def test_with_damping_and_the_pendulum_the_energy_only_falls() -> None:
    """SCAMP let go spinning and moving: its kinetic energy plus the pendulum's potential
    energy never rises from one tick to the next, and falls below 1 % in 120 s."""
    body = WaterBody(BodyModel.load("scamp"))
    body.velocity = (0.2, -0.1, 0.05, 0.4, -0.3, 0.6)
    model = body.model

    def total() -> float:
        up = body.world_up_in_body()
        return body.energy() + model.weight_n * model.cg_below_cb_m * (1.0 - up[2])

    last = first = total()
    for _ in range(round(120 / TICK_S)):
        body.step_props([0.0] * 6, TICK_S, (0.0, 0.0, 0.0))
        now = total()
        assert now <= last + 1e-12
        last = now
    assert last < 0.01 * first


def _steady(body: WaterBody, speeds: list[float], seconds: float = 90.0) -> tuple[float, ...]:
    body.reset()
    for _ in range(round(seconds / TICK_S)):
        body.step_props(speeds, TICK_S, (0.0, 0.0, 0.0))
    return body.velocity


@pytest.mark.parametrize("n", [100.0, -60.0, 127.0])
def test_scamp_reaches_the_specs_calibration_at_steady_state(n: float) -> None:
    """A pair run together at n reaches n/500 m/s along its axis; run opposed, n/163 rad/s
    about its axis: within 0.5 %, so that a station measuring steady rates cannot tell the
    body from the kinematics. Turning is measured with the pendulum, its damping and the
    props' reaction torque taken off: the pendulum holds roll and pitch at a tilt instead (the
    next test), and a reaction torque turns the body about a second axis as well."""
    scamp = BodyModel.load("scamp")
    mounts = tuple(replace(m, reaction=0.0) for m in scamp.props)
    damping = (*scamp.linear_damping[:3], 0.0, 0.0, 0.0)
    turning = replace(scamp, cg_below_cb_m=0.0, linear_damping=damping, props=mounts)
    for pair, (rot, trans) in enumerate([(3, 2), (4, 0), (5, 1)]):
        together = [0.0] * 6
        together[2 * pair] = together[2 * pair + 1] = n
        v = _steady(WaterBody(scamp), together, 150.0)
        assert v[trans] == pytest.approx(n / 500, rel=5e-3), (pair, v)
        opposed = [0.0] * 6
        opposed[2 * pair], opposed[2 * pair + 1] = n, -n
        w = _steady(WaterBody(turning), opposed)
        assert w[rot] == pytest.approx(n / 163, rel=5e-3), (pair, w)


def test_the_pendulum_holds_a_roll_command_at_the_tilt_its_moment_balances() -> None:
    """The props cannot roll SCAMP over: +-100 on pair 1 tilts it to asin(torque / W zg)."""
    scamp = BodyModel.load("scamp")
    body = WaterBody(scamp)
    _steady(body, [100.0, -100.0, 0.0, 0.0, 0.0, 0.0], 60.0)
    torque = 2 * scamp.props[0].thrust_forward * 0.30 * 100**2
    tilt = math.degrees(math.acos(body.world_up_in_body()[2]))
    assert tilt == pytest.approx(
        math.degrees(math.asin(torque / (scamp.weight_n * 0.01257))), rel=0.02
    )


def _fly(config: EmulatorConfig, commands: tuple[int, ...], seconds: float) -> Emulator:
    emu = Emulator(config)
    seq = p.SeqCounter()
    emu.receive(seq.frame(p.Arm(True))[1])
    for k in range(round(seconds / TICK_S)):
        emu.receive(seq.frame(p.MotorCmd(commands))[1])
        emu.run_until((k + 1) * TICK_S)
    return emu


@pytest.mark.parametrize(
    "commands", [(20, 20, 40, 40, -30, -30), (0, 0, 0, 0, 12, -12)], ids=["translate", "yaw"]
)
def test_slow_steady_motion_approaches_the_papers_kinematics(commands) -> None:
    """Reaction torque off, isotropic inertia: 300 s of a constant command on the body and on
    the kinematic vehicle, a slow straight translation or a slow yaw. The body's rates end
    within 0.5 % of the kinematics', and it trails them by exactly what spinning up against
    quadratic drag costs (v = v_end tanh(t / tau): ln 2 M / d along each axis it moves, 1.19 m
    for SCAMP, and ln 2 I / d in yaw, 0.83 rad, whatever the speed), within 5 %: after that it
    keeps pace. (A turn while translating does not: the body skids outwards, as a sphere with
    no keel must, to find the force that bends its path; the kinematics need none.)"""
    scamp = BodyModel.load("scamp")
    mounts = tuple(replace(m, reaction=0.0) for m in scamp.props)
    body = replace(scamp, inertia_kg_m2=(3.8, 3.8, 3.8), props=mounts)
    dynamic = _fly(EmulatorConfig(body=body), commands, 300)
    kinematic = _fly(EmulatorConfig(pendulum_tau_s=0.0), commands, 300)
    rates = Calibration().twist_from_speeds([float(c) for c in commands])
    velocity = dynamic.body.velocity  # type: ignore[union-attr]
    fossen = (*rates[3:], *rates[:3])
    for got, want in zip(velocity, fossen, strict=True):
        assert got == pytest.approx(want, rel=5e-3, abs=1e-6), (velocity, fossen)
    mass = body.mass_matrix()
    for i in range(3):  # no turn: body axes are world axes
        behind = kinematic.body.position[i] - dynamic.body.position[i]
        want = math.copysign(math.log(2) * mass[i][i] / body.quadratic_damping[i], fossen[i])
        assert behind == pytest.approx(want if fossen[i] else 0.0, rel=0.05, abs=1e-6), i
    behind_yaw = math.remainder(kinematic.body.yaw() - dynamic.body.yaw(), 2 * math.pi)
    want_yaw = math.copysign(math.log(2) * mass[5][5] / body.quadratic_damping[5], fossen[5])
    assert behind_yaw == pytest.approx(want_yaw if fossen[5] else 0.0, rel=0.05, abs=1e-6)


def test_without_a_body_the_truth_log_is_the_kinematic_vehicles(tmp_path) -> None:
    """No --body: the header has no body and no tick has a velocity (as before the body
    existed); with one, the header names it and every tick has nu."""
    register_port_handlers()
    for words, has_body in (([], False), (["--body", "scamp"], True)):
        truth = tmp_path / f"truth-{has_body}.jsonl"
        url = "sim://?" + "&".join(
            f"arg={w}" for w in ["--lockstep", "--truth-log", str(truth), *words]
        )
        port = serial.serial_for_url(url)
        port.write(p.SeqCounter().frame(p.Hello(p.PROTOCOL_VERSION))[1])
        port.read(port.in_waiting)
        port.close()
        lines = [json.loads(x) for x in truth.read_text().splitlines()]
        assert ("body" in lines[0]["config"]) is has_body
        assert lines[1:] and all(("nu" in t) is has_body for t in lines[1:])
    assert lines[0]["config"]["body"]["name"] == "scamp"


@pytest.mark.parametrize(
    ("words", "says"),
    [
        (["--body", "nosuch"], "nosuch: no such body file, and no bundled body of that name"),
        (["--body", "BAD"], "mass_kg: must be above 0"),
        (["--body", "UNKNOWN"], "drag: not a body key"),
        (["--body", "scamp", "--body-change", "lift=2"], "lift: not a body change"),
        (["--body", "scamp", "--body-change", "drag"], "must be KEY=VALUE, as drag=0.5"),
        (["--body-change", "drag=0.5"], "--body-change changes a --body: give --body"),
    ],
)
def test_a_bad_body_is_one_line_and_exit_2(tmp_path, words, says) -> None:
    (tmp_path / "BAD").write_text(
        "mass_kg = 0\ninertia_kg_m2 = [1, 1, 1]\nadded_mass = [0, 0, 0, 0, 0, 0]\n"
    )
    bundled = resources.files("firmware_sim") / "bodies" / "scamp.toml"
    (tmp_path / "UNKNOWN").write_text(bundled.read_text() + "drag = 1\n")
    run = subprocess.run(
        [sys.executable, "-m", "firmware_sim", *words], cwd=tmp_path,
        capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert says in lines[-1] and "Traceback" not in run.stderr, run.stderr


def test_a_body_file_gives_a_prop_its_own_mount() -> None:
    """[prop.5] misalign_deg tilts its thrust line towards the pair's rotation axis (yaw
    for pair 3): running it alone then pitches the body as well as pushing it."""
    scamp = BodyModel.load("scamp")
    tables = {
        "mass_kg": 75.75,
        "inertia_kg_m2": list(scamp.inertia_kg_m2),
        "added_mass": list(scamp.added_mass),
        "linear_damping": list(scamp.linear_damping),
        "quadratic_damping": list(scamp.quadratic_damping),
        "cg_below_cb_m": scamp.cg_below_cb_m,
        "prop_arm_m": 0.3,
        "prop": {"5": {"misalign_deg": 3.0, "thrust_reverse": 1e-4}},
    }
    body = BodyModel.from_tables(tables, "tilted")
    five = body.props[4]
    assert five.axis == pytest.approx((0.0, math.cos(math.radians(3)), math.sin(math.radians(3))))
    assert five.thrust_reverse == 1e-4 and five.thrust_forward == scamp.props[4].thrust_forward
    pitch = five.wrench(True)[4]  # about b2, per unit of n|n|
    assert pitch == pytest.approx(-0.3 * five.thrust_forward * math.sin(math.radians(3)))
    with pytest.raises(BodyError, match=r"prop\.7: props are numbered 1\.\.6"):
        BodyModel.from_tables(tables | {"prop": {"7": {}}}, "x")


def test_a_session_names_its_body_by_name_or_by_a_file_beside_it(tmp_path) -> None:
    """[sim] body = "scamp" is the vehicle's bundled body; a path is the session's file,
    resolved beside it (the folder's session.toml keeps it resolved); a missing one is one
    line before anything starts."""
    from station.session.spec.config import SessionError, load

    park = resources.files("station") / "bundled" / "sessions" / "park.toml"
    (tmp_path / "bodies").mkdir()
    (tmp_path / "bodies" / "mine.toml").write_text("mass_kg = 1\n")
    for value, words in (
        ("scamp", ("--body", "scamp")),
        ("bodies/mine.toml", ("--body", str(tmp_path / "bodies" / "mine.toml"))),
    ):
        session_file = tmp_path / "park.toml"
        text = park.read_text().replace("[sim]", f'[sim]\nbody = "{value}"', 1)
        session_file.write_text(text)
        session = load(session_file)
        at = session.sim_args.index("--body")
        assert session.sim_args[at : at + 2] == words
    session_file.write_text(text.replace("bodies/mine.toml", "bodies/none.toml"))
    with pytest.raises(SessionError, match="no such file"):
        load(session_file)


def test_a_changed_body_moves_as_its_changed_water_says() -> None:
    """[sim.body_change] / scamp-sim --body-change: the body file's coefficients changed, as
    a campaign draws a body known only roughly. The props stay the file's, so with half the
    drag a pair at 100 units runs sqrt(2) times the calibrated 0.2 m/s (thrust against
    quadratic drag); a prop's thrust line tilts as [prop.N] misalign_deg tilts it."""
    scamp = BodyModel.load("scamp")
    half = scamp.changed("drag", 0.5)
    assert half.quadratic_damping == pytest.approx([d / 2 for d in scamp.quadratic_damping])
    assert half.linear_damping == pytest.approx([d / 2 for d in scamp.linear_damping])
    assert half.props == scamp.props
    surge = [0.0, 0.0, 100.0, 100.0, 0.0, 0.0]  # pair 2 together: along b1
    assert _steady(WaterBody(half), surge, 150.0)[0] == pytest.approx(math.sqrt(2) * 0.2, rel=5e-3)
    heavier = scamp.changed("added_mass", 1.3).changed("pendulum", 1.2)
    assert heavier.added_mass == pytest.approx([1.3 * a for a in scamp.added_mass])
    assert heavier.cg_below_cb_m == pytest.approx(1.2 * scamp.cg_below_cb_m)
    tilted = scamp.changed("misalign_deg.5", 3.0)
    five = tilted.props[4]
    assert five.axis == pytest.approx((0.0, math.cos(math.radians(3)), math.sin(math.radians(3))))
    assert tilted.props[:4] == scamp.props[:4]
    for key, value, says in (
        ("lift", 2.0, "lift: not a body change"),
        ("misalign_deg", 1.0, "misalign_deg: not a body change"),
        ("misalign_deg.7", 1.0, r"misalign_deg\.7: props are numbered 1\.\.6"),
        ("drag", -1.0, "drag: a factor must be 0 or more"),
    ):
        with pytest.raises(BodyError, match=says):
            scamp.changed(key, value)


@pytest.mark.parametrize(
    ("sets", "says"),
    [
        (("sim.body_change.drag=0.5",), "sim.body_change: changes a body: give sim.body too"),
        (('sim.body="scamp"', "sim.body_change.drag=20"), "drag: must be a factor 0..10"),
        (('sim.body="scamp"', "sim.body_change.lift=2"), "lift: is not a key this table knows"),
        (('sim.body="scamp"', "sim.body_change.misalign_deg.9=1"), "9: props are numbered"),
    ],
)
def test_a_bad_body_change_is_one_line_before_anything_starts(sets, says) -> None:
    from station.session.spec.config import SessionError, load
    from station.session.spec.overrides import parse

    park = resources.files("station") / "bundled" / "sessions" / "park.toml"
    with pytest.raises(SessionError, match=says):
        load(park, overrides=[parse(s) for s in sets])


def test_a_session_hands_its_body_change_to_the_vehicle_and_keeps_it(tmp_path) -> None:
    """The changes go to the vehicle as --body-change, and the truth log's header holds
    the body as flown (the water the run's figures come from)."""
    from tests.session_helpers import ROOT

    run = subprocess.run(
        [sys.executable, "-m", "station", "run", "park", "--out", str(tmp_path),
         "--set", 'sim.body="scamp"', "--set", "sim.body_change.drag=0.5",
         "--set", "sim.body_change.misalign_deg.3=2", "--set", "level1.enabled=false"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode in (0, 1), run.stdout + run.stderr
    (folder,) = tmp_path.iterdir()
    header = json.loads((folder / "truth.jsonl").open().readline())["config"]["body"]
    scamp = BodyModel.load("scamp")
    assert header["quadratic_damping"] == pytest.approx([d / 2 for d in scamp.quadratic_damping])
    tilt = scamp.changed("misalign_deg.3", 2.0).props[2].axis
    assert header["props"][2]["axis"] == pytest.approx(list(tilt))
    assert "[sim.body_change]" in (folder / "session.toml").read_text()
