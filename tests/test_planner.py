"""The planner against the paper's printed numbers, and beyond them."""

import itertools
import math
import zlib

import numpy as np
import pytest

from station.planning import se3
from station.planning.actuators import VehiclePlan
from station.planning.authority import Authority, controllability, require_controllable
from station.planning.commands import (
    command_range,
    quantization_error,
    require_fits,
    sample_commands,
    stretch,
    to_commands,
)
from station.planning.errors import PlanningError
from station.planning.figures import accuracy_table, slope
from station.planning.flow import exact_flow
from station.planning.paper_scripts import experiment, park_a, park_b, script_a, script_b, yaw
from station.planning.refine import refine, synthesize


def end_error(script) -> float:
    return float(np.linalg.norm(se3.gamma(exact_flow(script)) - np.array(script.gamma_f)))


def test_yaw_reproduces_the_paper() -> None:
    s = yaw([0, 0, 0.2, 0, 0, 0], 22, 0.1, 10)
    assert s.params["T"] == pytest.approx(2.0)
    assert s.omega == pytest.approx(math.pi)
    assert -s.amplitudes["alpha1"] == pytest.approx(0.08, abs=5e-4)
    assert s.amplitudes["alpha2"] == pytest.approx(0.08, abs=5e-4)
    g = se3.gamma(exact_flow(s))
    assert g[2] == pytest.approx(0.2, abs=0.003)  # the yaw: misprint fixed, omega restored
    err = end_error(s)
    print(f"\nyaw terminal error {err:.4f} (eps^2 = 0.01): residual roll/pitch {g[:2]}")
    assert err < 3 * 0.1**2


def test_park_a_reproduces_the_paper() -> None:
    s = park_a([0, 0, 0, 0, 0.05, 0], 16, 0.05, 7)
    assert s.params["T"] == pytest.approx(2.0)
    assert -s.amplitudes["alpha3"] == pytest.approx(0.048, abs=5e-4)
    assert s.amplitudes["alpha4"] == pytest.approx(0.048, abs=5e-4)
    err = end_error(s)
    print(f"\npark-a terminal error {err:.5f} (paper: O(eps^2) = 0.0025)")
    assert err < 0.0025


def test_park_b_reproduces_the_paper_period_and_misses_its_accuracy_claim() -> None:
    s = park_b([0, 0, 0, 0, 0.05, 0], 16, 0.14, 3)
    assert s.params["T"] == pytest.approx(2.0)
    err = end_error(s)
    g = se3.gamma(exact_flow(s))
    print(f"\npark-b terminal error {err:.4f} (paper claims O(eps^3) = 0.0027); gamma {g}")
    assert 0.0027 < err < 0.03  # honest: as printed it does worse than claimed
    assert g[4] == pytest.approx(0.05, abs=0.005)
    assert refine(s).error < 1e-9


def test_experiment_script_matches_the_paper() -> None:
    s = experiment([0, 0, math.pi, 0, 0, 0], 58, 0.4, 6.25)
    assert s.params["T"] == pytest.approx(8.0)
    assert (s.params["t1"], s.params["t2"], s.params["t3"]) == pytest.approx((2, 52, 58))
    assert s.amplitudes == pytest.approx({"alpha1": 0.4, "alpha2": 0.4})
    assert math.degrees(se3.gamma(exact_flow(s))[2]) == pytest.approx(172.9, abs=0.1)


def test_bracket_depths_of_examples_a_b_c() -> None:
    a, b, c = (controllability(Authority.parse(n)) for n in "abc")
    assert (a.depth, b.depth, c.depth) == (1, 2, 3)
    assert a.kind == "single-bracket system"
    assert b.kind == "double-bracket system"
    assert c.kind == "triple-bracket system"
    assert a.direction_depth == {"A1": 0, "A2": 0, "A3": 0, "A4": 0, "A5": 1, "A6": 1}
    assert b.direction_depth == {"A1": 0, "A2": 0, "A3": 1, "A4": 0, "A5": 2, "A6": 1}


def test_uncontrollable_authority_is_refused_with_what_it_cannot_reach() -> None:
    with pytest.raises(PlanningError, match="never reach A2, A3, A5, A6"):
        require_controllable(Authority.parse("A1,A4"))
    with pytest.raises(PlanningError, match="cannot read"):
        Authority.parse("A1,Z9")


def test_roll_and_pitch_alone_reach_every_attitude_and_no_position() -> None:
    """The tank experiment's pairs: controllable on SO(3), not on SE(3). A target with no
    translation is synthesized exactly and moves the vehicle nowhere; one that asks a
    translation is refused, saying why."""
    roll_pitch = Authority.parse("A1,A2")
    c = controllability(roll_pitch)
    assert not c.controllable and c.attitude_controllable and c.attitude_depth == 1
    assert not controllability(Authority.parse("A1,A4")).attitude_controllable
    target = np.array([0.003, -0.002, 0.004, 0, 0, 0])
    found = synthesize(roll_pitch, target, 12.0)
    end = exact_flow(found.script)
    assert np.allclose(se3.gamma(end), target, atol=1e-9) and np.allclose(end[:3, 3], 0)
    with pytest.raises(PlanningError, match="rotations only: it reaches every attitude"):
        synthesize(roll_pitch, np.array([0, 0, 0.004, 0.001, 0, 0]), 12.0)


def test_authority_from_healthy_props_follows_the_spec_geometry() -> None:
    assert Authority.from_healthy_props(range(1, 7)).names == ("A1", "A2", "A3", "A4", "A5", "A6")
    yaw_dead = Authority.from_healthy_props({1, 2, 3, 4})
    assert yaw_dead.names == ("A1", "A2", "A4", "A6")  # roll, pitch, surge, heave
    lone = Authority.from_healthy_props({1, 2, 3, 4, 6})
    assert lone.names[-1] == "P6"
    # prop 6 alone: -yaw and +sway, in the ratio of the two calibrations
    assert lone.directions[-1] == pytest.approx([0, 0, -0.5, 0, 0.163, 0])


def _random_targets(n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        g = rng.uniform(-1, 1, 6)
        out.append(0.2 * g / np.abs(g).max() * rng.uniform(0.3, 1.0))
    return out


FAILURES = [
    (f"prop {p} dead", Authority.from_healthy_props(set(range(1, 7)) - {p})) for p in range(1, 7)
]
AUTHORITIES = [(f"example ({n})", Authority.parse(n)) for n in "abc"] + FAILURES


@pytest.mark.parametrize(("label", "authority"), AUTHORITIES, ids=[a[0] for a in AUTHORITIES])
def test_refined_scripts_reach_1e_9_within_15_newton_steps(label, authority) -> None:
    assert controllability(authority).controllable
    steps = []
    for g in _random_targets(3, seed=zlib.crc32(label.encode())):
        r = synthesize(authority, g, t_f=20.0, eps=0.1)
        assert r.error < 1e-9
        assert np.abs(se3.gamma(exact_flow(r.script)) - g).max() < 1e-9  # checked afresh
        steps.append(r.steps)
    print(f"\n{label}: Newton steps {steps}")
    assert max(steps) <= 15


@pytest.mark.parametrize("name", ["a", "b", "yaw", "park-a", "park-b"])
def test_refine_any_paper_script(name) -> None:
    build = {
        "a": lambda: script_a([0.02, -0.02, 0.03, 0.05, 0.04, -0.03], 20, 0.1, 4),
        "b": lambda: script_b([0.02, -0.02, 0.03, 0.05, 0.01, -0.03], 32, 0.14, 3),
        "yaw": lambda: yaw([0, 0, 0.2, 0, 0, 0], 22, 0.1, 10),
        "park-a": lambda: park_a([0, 0, 0, 0, 0.05, 0], 16, 0.05, 7),
        "park-b": lambda: park_b([0, 0, 0, 0, 0.05, 0], 16, 0.14, 3),
    }[name]
    s = build()
    r = refine(s)
    print(f"\n{name}: error {end_error(s):.2e} -> {r.error:.2e} in {r.steps} Newton steps")
    assert r.error < 1e-9 and r.steps <= 15


def test_accuracy_against_eps_has_the_papers_slopes() -> None:
    rows = accuracy_table()
    assert slope(rows["a"]) == pytest.approx(2.0, abs=0.15)
    assert slope(rows["b"]) == pytest.approx(3.0, abs=0.15)


def test_saturation_is_refused_naming_prop_time_and_command() -> None:
    s = park_b([0, 0, 0, 0, 0.05, 0], 16, 0.14, 3)
    b = Authority.parse("b")
    with pytest.raises(PlanningError, match=r"saturates prop 3 at t = [0-9.]+ s.*command 46\d"):
        require_fits(s, b)
    r = command_range(s, b)
    longer = stretch(s, r.stretch_needed * 1.001)
    assert command_range(longer, b).fits
    assert np.abs(exact_flow(longer) - exact_flow(s)).max() < 1e-10  # the same end point
    twice = stretch(stretch(s, 2.0), 1.5)  # stretching a stretched script compounds
    assert twice.params["stretch"] == pytest.approx(3.0)
    assert twice.name == "park-b (stretched x3)"
    assert twice.t_f == pytest.approx(3.0 * s.t_f)


def test_commands_follow_the_pair_mixing() -> None:
    s = yaw([0, 0, 0.2, 0, 0, 0], 22, 0.1, 10)
    t, cmds = sample_commands(s, Authority.parse("A1,A2"), 50)
    assert len(t) == 1100
    assert np.array_equal(cmds[:, 0], -cmds[:, 1])  # roll pair opposed
    assert np.array_equal(cmds[:, 2], -cmds[:, 3])  # pitch pair opposed
    assert not cmds[:, 4:].any()  # no yaw props
    assert np.abs(cmds).max() == round(0.0798 * math.pi * 163)  # alpha * omega * 163
    q = quantization_error(s, Authority.parse("A1,A2"), 50)
    assert 0 < q < 0.005


def test_8_bit_commands_keep_the_running_sum_of_the_speeds() -> None:
    t = np.arange(3000) / 50
    speeds = np.column_stack([3.3 * np.sin(0.2 * t), 0.4 + 0 * t, -0.7 + 0.1 * np.cos(t)])
    cmds = to_commands(speeds)
    assert np.abs(cmds - speeds).max() < 1.0  # each command within a unit of its speed
    # and the error does not add up: plain rounding would be 1200 units off on column 2
    assert np.abs(np.cumsum(cmds, axis=0) - np.cumsum(speeds, axis=0)).max() <= 0.5
    assert np.array_equal(to_commands(np.full((4, 1), 300.0)).ravel(), [127] * 4)


def _best_leg(
    candidates: tuple[tuple[float, tuple[float, ...]], ...],
    script: str,
    authority: str,
    good_enough: float = 0.0,
) -> VehiclePlan:
    """best_leg as Level 1 asks it: refined, compensated for the emulator's props (lag
    0.3 s, delay 0.1 s), at 50 Hz."""
    from protocol.vehicle import Calibration
    from station.planning.actuators import PropModel
    from station.session.control.leg_planner import LegRequest, best_leg

    request = LegRequest(
        candidates=candidates, script=script, authority=Authority.parse(authority),
        props=PropModel(0.3, 0.1), rate_hz=50.0, calibration=Calibration(), compensate=True,
        refined=True, good_enough=good_enough,
    )  # fmt: skip
    return best_leg(request)


def test_a_small_level_1_correction_is_predicted_to_land_within_a_tenth_of_a_mm() -> None:
    """2 mm of sway with Example (b) authority through lagging props, 48 s: the bracket motion
    is a small difference of large oscillations, so the 8-bit rounding decides how close the
    vehicle gets (plain rounding: 4.3 mm off)."""
    vp = _best_leg(((48.0, (0, 0, 0, 0, 0.002, 0)),), "b", "b")
    assert vp.predicted_error < 1e-4


def test_a_leg_says_which_of_the_targets_asked_it_was_planned_for() -> None:
    """Level 1 asks for several (duration, target) pairs, each aimed upstream for its own
    length, and the shortest predicted to land well enough is flown: the plan says which,
    so that summary.json's plans[].gamma is the target it was aimed at (it gave the first
    pair's: in a current 12 mm from the one flown)."""
    longer, shorter = (0, 0, 0, 0.002, 0.001, 0), (0, 0, 0, 0.0015, 0.001, 0)
    vp = _best_leg(((24.0, longer), (12.0, shorter)), "general", "a", good_enough=1e-3)
    assert vp.candidate == 1 and vp.script.t_f == pytest.approx(12.0)
    assert vp.predicted_gamma[3:5] == pytest.approx(shorter[3:5], abs=1e-4)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: script_a([0] * 6, 20, 0.1, 1), "M = 1 is below 1/\\(pi eps\\)"),
        (lambda: yaw([0, 0, 3, 0, 0, 0], 20, 0.1, 4), "too far from the identity"),
        (lambda: yaw([0, 0.1, 0.2, 0, 0, 0], 20, 0.1, 4), "gamma_2 must be 0"),
        (lambda: park_a([0] * 6, 16, 0.05, 7.5), "whole number"),
        (lambda: script_b([0] * 5, 16, 0.05, 7), "6 numbers"),
    ],
)
def test_bad_requests_are_one_clear_error(call, message) -> None:
    with pytest.raises(PlanningError, match=message):
        call()


def test_every_single_prop_failure_is_controllable_and_two_yaw_props_are_not_needed() -> None:
    for pair in itertools.combinations(range(1, 7), 2):
        a = Authority.from_healthy_props(set(range(1, 7)) - set(pair))
        assert controllability(a).controllable, pair


def test_large_maneuver_through_intermediate_target_points() -> None:
    from station.planning.planner import leg_target, plan

    g = np.array([0.3, 0.2, 0.5, 1.0, 0.5, 0.2])  # far beyond one script
    leg = leg_target(g, 10)
    assert np.allclose(se3.gamma(np.linalg.matrix_power(se3.from_gamma(leg), 10)), g)
    p = plan("general", tuple(g), t_f=200.0, authority="b", legs=10, stretch=True)
    assert p.error < 1e-9 and p.legs == 10
    with pytest.raises(PlanningError, match="intermediate target points \\(--legs\\)"):
        plan("yaw", (0, 0, 1.5, 0, 0, 0), t_f=88.0)
    refined = plan("yaw", (0, 0, 1.5, 0, 0, 0), t_f=88.0, legs=4, refined=True)
    assert refined.error < 1e-8
