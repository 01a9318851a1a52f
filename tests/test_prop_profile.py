"""Each prop as it really responds (firmware_sim.prop_profile): its own delay, lag and gain
each way, a deadband, a saturating curve; read from a profile file or --prop flags."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from firmware_sim.prop_profile import ProfileError, PropProfile, PropResponse
from firmware_sim.props import PropBank

TICK = 0.02


def test_the_curve_has_a_deadband_a_gain_each_way_and_saturates() -> None:
    prop = PropResponse(gain_forward=1.0, gain_reverse=0.5, deadband=4, saturation=100)
    assert prop.steady_speed(3) == prop.steady_speed(-4) == 0.0
    assert prop.steady_speed(14) == pytest.approx(100 * math.tanh(10 / 100))
    assert prop.steady_speed(-24) == pytest.approx(-100 * math.tanh(10 / 100))  # half the gain
    assert prop.steady_speed(127) < 100  # never past its saturation
    assert PropResponse().steady_speed(-77) == -77.0  # the ideal prop: speed = command


def _step(bank: PropBank, command: tuple[int, ...], ticks: int) -> list[list[float]]:
    out = []
    for _ in range(ticks):
        bank.advance(command)
        out.append(list(bank.speeds))
    return out


def test_each_prop_has_its_own_delay_and_its_lag_each_way() -> None:
    fast = PropResponse(delay_s=0.0, lag_forward_s=0.1, lag_reverse_s=0.5)
    slow = PropResponse(delay_s=0.2, lag_forward_s=0.3, lag_reverse_s=0.3)
    bank = PropBank(TICK, PropProfile((fast, slow, fast, fast, fast, fast)))
    speeds = _step(bank, (50, 50, -50, 0, 0, 0), 40)
    for k, row in enumerate(speeds, 1):
        t = k * TICK
        assert row[0] == pytest.approx(50 * (1 - math.exp(-t / 0.1)))  # forward lag
        assert row[2] == pytest.approx(-50 * (1 - math.exp(-t / 0.5)))  # reverse lag
        late = max(0.0, t - 0.2)  # ten ticks of delay
        assert row[1] == pytest.approx(50 * (1 - math.exp(-late / 0.3)), abs=1e-9)


def test_a_uniform_profile_is_the_ideal_prop_of_lag_and_delay() -> None:
    bank = PropBank(TICK, PropProfile.uniform(0.3, 0.1))
    speeds = _step(bank, (100,) * 6, 30)
    for k, row in enumerate(speeds, 1):
        late = max(0.0, k * TICK - 0.1)
        assert row == pytest.approx([100 * (1 - math.exp(-late / 0.3))] * 6)


def test_a_profile_file_gives_defaults_and_each_props_own(tmp_path: Path) -> None:
    path = tmp_path / "vehicle.toml"
    path.write_text("lag = 0.2\ndelay = 0.06\n[prop.3]\ngain_reverse = 0.7\nsaturation = 90\n")
    profile = PropProfile.load(path, PropResponse())
    assert profile.props[0] == PropResponse(delay_s=0.06, lag_forward_s=0.2, lag_reverse_s=0.2)
    assert profile.props[2].gain_reverse == 0.7 and profile.props[2].saturation == 90
    assert profile.props[2].lag_forward_s == 0.2  # the file's default under its own values
    again = PropProfile.from_tables(tomllib.loads(_toml(profile.as_tables())), PropResponse())
    assert again == profile


def _toml(tables: dict) -> str:
    import tomli_w

    return tomli_w.dumps(tables)


@pytest.mark.parametrize(
    ("text", "names"),
    [
        ("colour = 3\n", "colour: not a prop key"),
        ("lag = -1\n", "lag_forward_s = -1.0"),
        ("gain = 'big'\n", "gain: must be a number"),
        ("[prop.7]\nlag = 1\n", "prop.7: props are numbered 1..6"),
        ("[prop.2]\ndeadband = 200\n", "prop.2.deadband = 200.0"),
        ("lag = nan\n", "lag: must be a finite number"),
        ("lag = \n", "not TOML"),
    ],
)
def test_a_bad_profile_names_what_is_wrong(tmp_path: Path, text: str, names: str) -> None:
    path = tmp_path / "vehicle.toml"
    path.write_text(text)
    with pytest.raises(ProfileError, match=None) as caught:
        PropProfile.load(path, PropResponse())
    assert str(caught.value).startswith(f"{path}: ") and names in str(caught.value)


def test_scamp_sim_takes_a_profile_and_per_prop_flags(tmp_path: Path) -> None:
    import argparse

    from firmware_sim.cli import build_parser, config_from_args

    path = tmp_path / "vehicle.toml"
    path.write_text("[prop.1]\ngain_reverse = 0.6\n")
    args: argparse.Namespace = build_parser().parse_args(
        ["--lag", "0.4", "--prop-profile", str(path), "--prop", "2:deadband=3"]
    )
    profile = config_from_args(args).prop_profile()
    assert profile.props[0].gain_reverse == 0.6 and profile.props[0].lag_forward_s == 0.4
    assert profile.props[1].deadband == 3
    assert config_from_args(build_parser().parse_args([])).props is None  # ideal, as always
