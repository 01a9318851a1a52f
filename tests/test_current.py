"""Level 1's water current: measured from the vehicle's drift while its props are still,
never from what a flight missed by."""

import math
import re
from collections.abc import Callable

import numpy as np
import pytest

from station.session.control.aim import Aim
from station.session.control.current import StillWaterCurrent
from station.session.control.level1 import Level1
from station.session.spec.config import Level1Settings

CURRENT = np.array([0.02, -0.01, 0.0])  # m/s


def _still_spell(est: StillWaterCurrent, t0: float, t1: float, p0: np.ndarray) -> np.ndarray:
    """STATUS at 50 ms with every prop at 0, POSE at 100 ms, the water carrying the vehicle."""
    p = p0
    for k in range(round((t1 - t0) / 0.05)):
        t = t0 + 0.05 * k
        est.status(t, (0,) * 6)
        if k % 2 == 0:
            p = p0 + CURRENT * (t - t0)
            est.pose(t, p)
    return p


def test_the_current_is_the_drift_while_the_props_are_still() -> None:
    est = StillWaterCurrent(settle_s=1.0)
    assert not est.velocity().any()  # nothing measured yet
    _still_spell(est, 0.0, 3.0, np.zeros(3))
    assert est.velocity() == pytest.approx(CURRENT, abs=1e-9)


def test_a_flight_and_the_props_spinning_down_are_not_taken_for_water() -> None:
    est = StillWaterCurrent(settle_s=1.0)
    p = _still_spell(est, 0.0, 2.0, np.zeros(3))
    # a flight: the props turn, and the vehicle ends 18 mm from where the water alone
    # would have carried it (a command it got late, say)
    for k in range(200):
        t = 2.0 + 0.05 * k
        est.status(t, (0, 0, 40, 40, 0, 0) if k < 180 else (0,) * 6)
        if k % 2 == 0:
            est.pose(t, p + CURRENT * (t - 2.0) + np.array([0.018, 0, 0]) * k / 200)
    p = p + CURRENT * 10.0 + np.array([0.018, 0, 0])
    # spinning down: 1 s after the last STATUS with a prop turning, the spell counts again
    _still_spell(est, 12.0, 14.0, p)
    assert est.velocity() == pytest.approx(CURRENT, abs=1e-9)


def test_still_water_reads_as_still() -> None:
    est = StillWaterCurrent(settle_s=0.0)
    est.status(0.0, (0,) * 6)
    est.pose(0.0, np.zeros(3))
    est.pose(2.0, np.array([1e-5, 0.0, 0.0]))  # 5 um/s: the lag's tail, not water
    assert not est.velocity().any()


def test_a_flight_whose_first_commands_read_0_is_not_taken_for_water() -> None:
    """A script starts gently: for its first half second the props turn at under half a
    unit, which STATUS rounds to 0, and the vehicle already moves (0.4 mm/s here, in still
    water). Told the flight starts, the estimate ends its spell there; it used to take that
    motion for a current of 0.38 mm/s, and aim a later correction 5 mm upstream of it."""
    est = StillWaterCurrent(settle_s=1.0)
    p = np.zeros(3)
    for k in range(40):  # 2 s still, then the flight's first 0.5 s reads as still
        t = 0.05 * k
        est.status(t, (0,) * 6)
        if k == 30:
            est.commanding(1.5, 20.0)
        if k % 2 == 0:
            p = np.array([0.0004 * max(0.0, t - 1.5), 0, 0])
            est.pose(t, p)
    assert not est.velocity().any()


def _three_spells(
    position: Callable[[int, float], np.ndarray], poses: int, every_s: float
) -> StillWaterCurrent:
    """Three still spells `every_s` apart, each of `poses` POSEs 100 ms apart at
    `position(spell, seconds into it)`, then a flight's STATUS."""
    est = StillWaterCurrent(settle_s=0.0)
    for spell in range(3):
        t0 = every_s * spell
        for k in range(poses):
            t = t0 + 0.1 * k
            est.status(t, (0,) * 6)
            est.pose(t, position(spell, t - t0))
        est.status(t0 + 0.1 * poses, (0, 0, 40, 40, 0, 0))  # the next flight
    return est


def _noisy_spells(current: np.ndarray, sigma_m: float, seed: int) -> StillWaterCurrent:
    """Three still spells of 2 s between flights (each flight moved the vehicle 5 cm), POSE
    at 100 ms from a tracking system with `sigma_m` of normal error on each axis."""
    rng = np.random.default_rng(seed)
    moved = current * 10.0 + np.array([0.0, 0.05, 0.0])  # from one spell's start to the next

    def position(spell: int, dt: float) -> np.ndarray:
        return spell * moved + current * dt + rng.normal(0.0, sigma_m, 3)

    return _three_spells(position, 20, 10.0)


@pytest.mark.parametrize("seed", range(5))
def test_tracking_noise_in_still_water_reads_as_still(seed: int) -> None:
    """0.5 mm of tracking noise: the drift from a spell's first POSE to its last is off by
    0.2 mm/s or so, which Level 1 took for a current and aimed corrections millimetres
    upstream of; fitted through every POSE and weighed against its own scatter, it is
    noise."""
    assert not _noisy_spells(np.zeros(3), 0.0005, seed).velocity().any()


@pytest.mark.parametrize("seed", range(5))
def test_a_current_is_measured_through_tracking_noise(seed: int) -> None:
    v = _noisy_spells(CURRENT, 0.0005, seed).velocity()
    # the slope's standard error here is 0.12 mm/s on each axis
    assert v == pytest.approx(CURRENT, abs=4e-4)


@pytest.mark.parametrize("current", [np.zeros(3), CURRENT])
def test_the_tracking_noise_is_measured_through_the_drift(current: np.ndarray) -> None:
    """0.5 mm of noise, three spells of 20 POSEs: each estimate within 20 % (the steps
    between 57 pairs of POSEs), their mean over six seeds within 5 %."""
    noise = [_noisy_spells(current, 0.0005, seed).tracking_noise() for seed in range(6)]
    assert noise == pytest.approx([0.0005] * 6, rel=0.2)
    assert np.mean(noise) == pytest.approx(0.0005, rel=0.05)
    assert _noisy_spells(current, 0.0, 1).tracking_noise() == pytest.approx(0.0, abs=1e-9)


def test_a_vehicle_still_coasting_is_not_taken_for_tracking_noise() -> None:
    """A body in water coasts after each flight, its speed falling from 20 mm/s with a
    3-s time constant, under exact tracking: the POSEs stray up to about a centimetre from
    a steady drift, but from one POSE to the next its speed barely changes. The noise
    estimate stays under 0.1 mm (it said 18.8 mm on the scamp body, whose tracking is
    exact)."""

    def position(spell: int, dt: float) -> np.ndarray:
        coasted = 0.02 * 3.0 * (1 - np.exp(-dt / 3.0))
        return np.array([coasted, 0.05 * spell, 0.0])

    est = _three_spells(position, 60, 20.0)
    assert est.tracking_noise() < 1e-4


def _level1_advice(samples: int, noise_m: float, capsys) -> str:
    """What Level 1 says of `noise_m` of tracking noise against park's 0.5 mm tolerance."""
    from dataclasses import replace

    from station.session.control.aim import Aim
    from station.session.control.level1 import Level1
    from station.session.spec.config import load
    from tests.session_helpers import SESSIONS

    session = load(SESSIONS / "park.toml")
    settings = replace(session.level1, pose_samples=samples)
    aim = Aim(_noisy_spells(np.zeros(3), noise_m, 2), session.stream_hz, session.pose_ms, 0.6)

    class Sayer:  # a pilot that only speaks: the warning needs nothing else
        def say(self, text: str, level: str = "info") -> None:
            print(text)

    Level1(settings, aim, Sayer()).warn_of_tracking_noise()  # type: ignore[arg-type]
    return capsys.readouterr().out


def test_level1_says_when_no_number_of_poses_will_do(capsys) -> None:
    out = _level1_advice(50, 0.005, capsys)  # 5 mm of noise
    assert "even 50 POSEs (the most) need a tolerance of" in out, out


@pytest.mark.parametrize(("samples", "warned"), [(1, True), (14, False)])
def test_level1_says_when_its_measurements_are_within_the_noise(
    samples: int, warned: bool, capsys
) -> None:
    """0.5 mm of tracking noise against park's 0.5 mm tolerance: one POSE a measurement is
    0.9 mm off, and the station says how many would do; 14 do."""
    out = _level1_advice(samples, 0.0005, capsys)
    if warned:
        assert "leaves a measurement of 1 POSE(s)" in out, out
        assert "more than half the 0.5 mm tolerance" in out
        needed = int(re.search(r"pose_samples = (\d+) would do", out).group(1))
        assert 10 <= needed <= 16  # 12 sigma^2 / tolerance^2 for the noise as measured
    else:
        assert out == ""


def _held_line(
    current: StillWaterCurrent, off_x_m: float, final_t: float, referred_back_s: float = 0.0
) -> str:
    """What Level 1 says of a final measurement `off_x_m` along x from the target at
    `final_t`, having met its 0.5 mm tolerance at t = 30 s with `current` as measured."""
    said: list[str] = []

    class Said:
        def say(self, text: str, level: str = "info") -> None:
            said.append(text)

        def attitude_only(self) -> bool:
            return False

    aim = Aim(current, 50.0, 100, 0.6)
    settings = Level1Settings(tolerance_mm=0.5, pose_samples=1)  # one POSE a measurement
    level1 = Level1(settings, aim, Said())  # type: ignore[arg-type]
    level1.met = (30.0, 0.3, 0.0)
    final = np.eye(4)
    final[:3, 3] = [off_x_m, 0.0, 0.0]
    level1.held(final, np.eye(4), final_t, referred_back_s)
    (line,) = said
    return line


def test_a_final_measurement_off_by_its_noise_is_not_said_to_have_drifted() -> None:
    """Level 1 met 0.5 mm; the final POSE, 0.1 s later, reads 2.9 mm off in still water under
    0.85 mm of tracking noise. That is the measurement's noise, not a drift, and the line says
    so with the figure (level2-gentle's run 6 said "it drifted")."""
    line = _held_line(_noisy_spells(np.zeros(3), 0.85e-3, 1), 0.0029, 30.1)
    assert "the tracking noise leaves a measurement about 1." in line, line
    assert "drifted" not in line


def test_a_final_measurement_referred_back_to_the_landing_says_so_and_its_noise() -> None:
    """In 1 mm/s under 0.85 mm of noise, the final POSE taken 0.1 s after Level 1 met its
    tolerance and referred back along the drift to that moment (the drift taken out) reads
    2.9 mm off: the line says it was referred back, and that the rest is the noise."""
    line = _held_line(_noisy_spells(np.array([1e-3, 0, 0]), 0.85e-3, 1), 0.0029, 30.0, 0.1)
    assert "taken 0.10 s later with the props at zero and referred back" in line, line
    assert "the tracking noise leaves a measurement about 1." in line
    assert "drifted" not in line


def test_a_final_measurement_the_current_moved_says_it_drifted() -> None:
    """Exact tracking in 1 mm/s: 5 s at zero after Level 1 met its tolerance carry the
    vehicle 5 mm, and the line says it drifted with the current."""
    line = _held_line(_noisy_spells(np.array([1e-3, 0, 0]), 0.0, 1), 0.005, 35.0)
    assert "it drifted with the current (about 1.0 mm/s)" in line, line


def test_a_landing_measured_by_several_poses_is_aimed_for_the_drift_to_their_mean_time() -> None:
    """A measurement is the mean of its POSEs, at the mean of their times: (samples - 1) / 2
    POSE periods after the first. The aim upstream allows for the water's drift until then:
    five POSEs at 100 ms carry the vehicle 0.2 s longer than one."""
    est = StillWaterCurrent(settle_s=1.0)
    _still_spell(est, 0.0, 3.0, np.zeros(3))
    aim = Aim(est, 50.0, 100, 0.6)
    goal = np.eye(4)
    goal[:3, 3] = [0.3, 0.0, 0.0]
    one = aim.upstream(np.eye(4), goal, 20.0)
    aim.samples = 5
    five = aim.upstream(np.eye(4), goal, 20.0)
    assert five[3:] - one[3:] == pytest.approx(-CURRENT * 0.2, abs=1e-9)


def _aim_on_the_grids() -> Aim:
    """An aim in a measured current, on a command stream of 50 Hz and POSEs every 100 ms,
    the last stamped 3.09 s: a pose measured at 3.04 s, its flight scheduled 1.5 s later
    (1.5 times the first planning's allowance of 1 s)."""
    est = StillWaterCurrent(settle_s=1.0)
    _still_spell(est, 0.0, 3.0, np.zeros(3))
    aim = Aim(
        est,
        50.0,
        100,
        1.04,
        next_deadline=lambda t: math.ceil(t * 50 - 1e-9) / 50,
        forecast_extra_s=1.1,
        last_pose_t=lambda: 3.09,
    )
    aim.pose_t = 3.04
    aim.schedule()
    return aim


def test_a_flight_is_aimed_for_the_drift_to_the_pose_that_will_measure_its_landing() -> None:
    """The flight starts on the stream's first deadline after its scheduled start (4.54 s);
    20 s and 1.04 s of settling later, the first POSE on the POSEs' grid is stamped 25.59 s,
    and that POSE measures the landing: the aim counts the drift from 3.04 s to it, 22.55
    s, not the average of half a stream and half a POSE period (22.6 s)."""
    aim = _aim_on_the_grids()
    assert aim.start_at == pytest.approx(4.54)
    assert aim.landing_measured_from(4.54, 20.0) == pytest.approx(25.59)
    assert aim.drift_span(20.0) == pytest.approx(22.55)
    # a known push the plan's forecast carries itself over the props' delay, the flight
    # and their settling (1.1 s more than the flight): the aim, the rest alone
    assert aim.rest_span(20.0) == pytest.approx(22.55 - 20.0 - 1.1)
    goal = np.eye(4)
    goal[:3, 3] = [0.3, 0.0, 0.0]
    aimed = aim.upstream(np.eye(4), goal, 20.0)
    assert aimed[3] == pytest.approx(0.3 - aim.drift[0] * 22.55, abs=1e-9)


def test_another_plan_that_would_run_past_the_start_moves_the_start_later() -> None:
    """A flight aimed again (Level 1's re-aims), each plan taking 0.5 s: where one more
    plan would end past the scheduled start, the start moves to 1.5 plans from now, and
    what is aimed from then on counts the drift to the later start."""
    aim = _aim_on_the_grids()
    aim.planned(3.54, 0.5)
    aim.replanning(3.54)
    assert aim.start_at == pytest.approx(4.54)  # 3.54 + 0.75 is before it: as scheduled
    aim.planned(4.04, 0.5)
    aim.replanning(4.04)
    assert aim.start_at == pytest.approx(4.79)
    assert aim.drift_span(20.0) == pytest.approx(22.85)  # from 3.04 to the POSE at 25.89


def test_with_a_prop_held_against_a_stuck_one_the_estimate_is_the_water_alone() -> None:
    """Prop 5 stuck at 4 and prop 6 held at 4 push 8 mm/s of sway in the body frame: at rest
    the vehicle drifts with the water and that push, seen at its attitude (here yawed 90
    degrees: the push is along world -x). The estimate restarts (its spells measured
    another drift), counts a STATUS within a unit of the held speeds as at rest, and takes
    the push off."""
    est = StillWaterCurrent(settle_s=1.0)
    _still_spell(est, 0.0, 3.0, np.zeros(3))
    push = np.array([0.0, 0.008, 0.0])
    yawed = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    est.restart((0, 0, 0, 0, 4, 4), push)
    assert est.estimate() is None  # what was measured before the switch is dropped
    p0 = np.array([0.1, 0.2, 0.0])
    for k in range(80):
        t = 10.0 + 0.05 * k
        est.status(t, (0, 0, 0, 0, 4, 3 if k % 3 else 4))  # prop 6 reads a unit low at times
        if k % 2 == 0:
            est.pose(t, p0 + (CURRENT + yawed @ push) * (t - 10.0), yawed)
    assert est.velocity() == pytest.approx(CURRENT, abs=1e-9)
    est.status(14.0, (0, 0, 0, 0, 4, 9))  # prop 6 commanded on: a flight, not rest
    est.pose(14.0, p0)
    est.restart((0,) * 6)  # the stuck prop recovered: every prop still at 0 again
    assert est.push is None and est.estimate() is None
