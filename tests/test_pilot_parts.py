"""The pilot's parts on their own: the bracket cycles' physics, the mixer, the sticks, and
the three files a user writes (a script, a gamepad map, a --fault)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import protocol as p
from protocol.vehicle import Calibration
from station.hand.faults import FaultSpecError, parse_fault
from station.hand.flight import CycleBook, HandFlight
from station.hand.gamepad import GamepadError, read_map
from station.hand.mixer import Mixer
from station.hand.scripted import ScriptError, read_script
from station.hand.sticks import AXES, KeySticks, Sticks
from station.planning import se3
from station.planning.bracket_cycles import bracket_cycles, direct_axes

YAW_DEAD = p.ALL_PROPS_OK & ~0b110000


def test_each_lost_pair_leaves_its_two_directions_to_single_brackets() -> None:
    """A lost pair takes its rotation and its translation; each is one bracket of two the
    props left push (the tank experiment: yaw from roll and pitch)."""
    expected = {
        0: {"roll": ("pitch", "yaw"), "heave": ("pitch", "surge")},
        1: {"pitch": ("roll", "yaw"), "surge": ("yaw", "sway")},
        2: {"yaw": ("roll", "pitch"), "sway": ("roll", "heave")},
    }
    for pair, brackets in expected.items():
        ok = p.ALL_PROPS_OK & ~(0b11 << (2 * pair))
        cycles = bracket_cycles(ok, Calibration(), 4.0, 0.3)
        assert {a: (c.first, c.second) for a, c in cycles.items()} == brackets
        for axis, c in cycles.items():
            e = np.eye(6)
            along = se3.bracket(e[AXES.index(c.first)], e[AXES.index(c.second)])
            assert abs(along[AXES.index(axis)]) == 1.0


def test_a_cycle_closes_the_borrowed_axes_and_moves_along_its_own_at_the_rate_it_says() -> None:
    cycle = bracket_cycles(YAW_DEAD, Calibration(), 4.0, 0.3)["yaw"]
    for rate in (cycle.top, 0.3 * cycle.top, -0.7 * cycle.top):
        loop = cycle.loop_for(rate)
        # one cycle of the exact flow, with its closing offsets
        steps = 4000
        dt = cycle.period_s / steps
        x = np.eye(4)
        for k in range(steps):
            u, _ = cycle.controls((k + 0.5) * dt, loop)  # the closing offsets in
            x = x @ se3.exp(u * dt)
        net = se3.log(x)
        assert abs(net[2] / cycle.period_s - rate) < 1e-3 * abs(rate)
        assert abs(net[0]) < 1e-4 and abs(net[1]) < 1e-4  # roll and pitch back where they were
        assert np.abs(net[3:]).max() < 1e-12  # rotations only: no translation


def test_the_largest_cycle_fits_in_8_bits_with_the_lag_compensated() -> None:
    cycle = bracket_cycles(YAW_DEAD, Calibration(), 4.0, 0.3)["yaw"]
    assert cycle.peak_command(cycle.r_max) <= 0.95 * 127 + 1e-9
    # a cycle twice as long reaches further (the area grows faster than the time)
    longer = bracket_cycles(YAW_DEAD, Calibration(), 8.0, 0.3)["yaw"]
    assert longer.top > cycle.top


def test_the_mixer_scales_a_demand_whole_and_leaves_a_broken_pair_at_zero() -> None:
    mixer = Mixer(Calibration())
    twist = np.zeros(6)
    twist[1] = mixer.top(True)  # full pitch
    twist[3] = mixer.top(False)  # full surge
    commands, kept = mixer.commands(mixer.speeds(twist), p.ALL_PROPS_OK)
    assert kept == pytest.approx(0.5)
    assert commands == pytest.approx((0, 0, 127, 0, 0, 0))
    twist = np.array([0.1, 0, 0.1, 0, 0, 0])
    commands, _ = mixer.commands(mixer.speeds(twist), p.ALL_PROPS_OK & ~0b100000)
    assert commands[4] == commands[5] == 0.0 and commands[0] == pytest.approx(16.3)


def test_a_stick_let_go_ends_its_demand_at_the_next_command_and_grows_rate_limited() -> None:
    book = CycleBook(Calibration(), 4.0, 0.3)
    flight = HandFlight(Mixer(Calibration()), book)
    flight.set_sticks(Sticks(surge=1.0))
    flight.next_command(0.0)
    first = flight.next_command(0.02)
    assert 0 < first[2] < 127  # 2 tops a second: 4 % of full after 20 ms
    for k in range(2, 40):
        flight.next_command(0.02 * k)
    assert flight.next_command(0.8)[2] == pytest.approx(127.0)
    flight.set_sticks(Sticks())
    assert flight.next_command(0.82) == (0.0,) * 6


def test_the_direct_axes_are_those_of_whole_pairs() -> None:
    assert direct_axes(p.ALL_PROPS_OK) == AXES
    assert direct_axes(YAW_DEAD) == ("roll", "pitch", "surge", "heave")
    assert direct_axes(p.ALL_PROPS_OK & ~0b1) == ("pitch", "yaw", "surge", "sway")


def test_keys_move_a_stick_a_step_at_a_time_up_to_its_top() -> None:
    keys = KeySticks(steps=5)
    for _ in range(7):
        sticks = keys.press("yaw", 1)
    assert sticks.yaw == 1.0
    assert keys.press("yaw", -1).yaw == pytest.approx(0.8)
    assert keys.centre().centred
    assert Sticks(roll=3.0).roll == 1.0
    with pytest.raises(ValueError, match="not a number"):
        Sticks(yaw=math.nan)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("5,6:DEAD@10", ((5, 6), p.FaultKind.DEAD, 0, 10.0)),
        ("3:STUCK=20", ((3,), p.FaultKind.STUCK, 20, None)),
        ("1:weak=50@2.5", ((1,), p.FaultKind.WEAK, 50, 2.5)),
        ("2:RECOVER@4", ((2,), p.FaultKind.RECOVER, 0, 4.0)),
    ],
)
def test_a_fault_is_read(text, expected) -> None:
    fault = parse_fault(text)
    assert (fault.props, fault.kind, fault.value, fault.at) == expected


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("7:DEAD", "props are numbers 1..6"),
        ("5:BROKEN", "KIND is one of"),
        ("5:DEAD=3", "DEAD takes no value"),
        ("5:WEAK=150", "WEAK"),
        ("5:STUCK=20@x", "write PROPS:KIND"),
        ("DEAD", "write PROPS:KIND"),
    ],
)
def test_a_bad_fault_names_what_is_wrong(text, says) -> None:
    with pytest.raises(FaultSpecError, match=re.escape(says)):
        parse_fault(text)


@pytest.mark.parametrize(
    ("body", "says"),
    [
        ("", "no [[at]] moments"),
        ("[[at]]\nyaw = 0.5\n", "at[1].t must be vehicle seconds"),
        ("[[at]]\nt = 2\n[[at]]\nt = 1\n", "at[2].t = 1 is before"),
        ("[[at]]\nt = 1\nspin = 1\n", "unknown key 'spin'"),
        ("[[at]]\nt = 1\nquit = true\nyaw = 0.2\n", "one action or some axes"),
        ("speed = 3\n[[at]]\nt = 1\n", "unknown key 'speed'"),
        ("[[at]\n", "not TOML"),
    ],
)
def test_a_bad_script_names_the_moment_and_key(tmp_path, body, says) -> None:
    f = tmp_path / "s.toml"
    f.write_text(body)
    with pytest.raises(ScriptError, match=re.escape(says)):
        read_script(f)


def test_the_bundled_gamepad_map_reads_and_maps_sticks_with_a_deadzone() -> None:
    m = read_map()
    axes = {1: -32768, 0: 1000, 3: 32767, 4: 0, 2: -32768, 5: 32767}
    sticks = m.sticks(lambda i: axes.get(i, 0), lambda i: i == 4)
    assert sticks.surge == 1.0 and sticks.sway == 0.0 and sticks.yaw == 1.0
    assert sticks.heave == 1.0 and sticks.roll == -1.0


@pytest.mark.parametrize(
    ("body", "says"),
    [
        ("deadzone = 2\n", "deadzone must be a fraction"),
        ("[axes]\nspin = { axis = 1 }\n", "no such axis"),
        ("[axes]\nyaw = { axis = 1, buttons = [1, 2] }\n", "give one of"),
        ("[axes]\nyaw = { axis = 99 }\n", "SDL number 0..63"),
        ("[buttons]\nfire = 3\n", "no such action"),
        ("[axes]\nyaw = { triggers = [1] }\n", "must be [PLUS, MINUS]"),
    ],
)
def test_a_bad_gamepad_map_names_the_key(tmp_path, body, says) -> None:
    f = tmp_path / "pad.toml"
    f.write_text(body)
    with pytest.raises(GamepadError, match=re.escape(says)):
        read_map(f)
