"""The identification's fits, fed what a vehicle with known props reports: the emulator's
own prop bank (firmware_sim), read as STATUS reads it (whole command units, every STATUS
period), must give back the delay, lag, gain and deadband it was built with."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.prop_profile import PropProfile, PropResponse
from firmware_sim.props import PropBank
from station.identify.calibration_fit import fit_line
from station.identify.step_fit import deadband, fit_step, gain

TICK = 0.02


def _readings(prop: PropResponse, schedule: list[tuple[float, int]], status_s: float = 0.02):
    """(t, rounded speed) every STATUS period for a command schedule [(until_s, command)]."""
    bank = PropBank(TICK, PropProfile((prop,) * 6))
    t, out_t, out_s = 0.0, [], []
    next_status = 0.0
    for until, command in schedule:
        while t < until - 1e-9:
            bank.advance((command,) * 6)
            t += TICK
            if t >= next_status - 1e-9:
                out_t.append(t)
                out_s.append(round(bank.speeds[0]))
                next_status += status_s
    return out_t, out_s


@pytest.mark.parametrize(
    "prop",
    [
        PropResponse(delay_s=0.1, lag_forward_s=0.3, lag_reverse_s=0.3),
        PropResponse(delay_s=0.0, lag_forward_s=0.15, lag_reverse_s=0.6, gain_reverse=0.7),
        PropResponse(delay_s=0.2, lag_forward_s=0.6, lag_reverse_s=0.2, deadband=6),
    ],
)
def test_a_step_and_a_reversal_give_back_the_delay_lag_and_gain_each_way(prop) -> None:
    c = 100
    t, s = _readings(prop, [(1.0, 0), (4.0, c), (7.0, -c), (10.0, 0)])
    forward = fit_step(t, s, 1.0, 4.0)
    reverse = fit_step(t, s, 4.0, 7.0)
    # each figure within its stated uncertainty's reach, and the uncertainty small enough
    # to tell these props apart: a tick (20 ms) for the delay, 10% for the lag
    assert forward.delay.value == pytest.approx(prop.delay_s, abs=TICK + 3 * forward.delay.sigma)
    assert forward.lag.value == pytest.approx(prop.lag_forward_s, rel=0.1)
    assert reverse.lag.value == pytest.approx(prop.lag_reverse_s, rel=0.1)
    band = deadband(*_staircase(prop))
    assert band.value == pytest.approx(prop.deadband, abs=1.0)
    assert gain(forward.settled, c, band).value == pytest.approx(prop.gain_forward, rel=0.02)
    assert gain(reverse.settled, -c, band).value == pytest.approx(prop.gain_reverse, rel=0.02)
    assert forward.residual_rms < 1.0  # the rounding's, not a wrong model's


def _staircase(prop: PropResponse) -> tuple[list[int], list[float]]:
    commands, speeds = [], []
    for command in range(1, 16):
        _, s = _readings(prop, [(prop.delay_s + 6 * prop.lag_forward_s + 0.1, command)])
        commands.append(command)
        speeds.append(s[-1])
    return commands, speeds


def test_figure_11_gives_back_163_units_per_rad_s_and_shows_a_curve_that_bends() -> None:
    commands = [-120, -80, -40, 40, 80, 120]
    rates = [c / 163 for c in commands]
    line = fit_line(commands, rates)
    assert line.units_per_rate.value == pytest.approx(163, rel=1e-9)
    assert line.straight
    bent = fit_line(commands, [100 * np.tanh(c / 100) / 163 for c in commands])
    assert not bent.straight  # the saturation shows in the residuals
    noisy = fit_line(commands, [r + 0.002 * (-1) ** k for k, r in enumerate(rates)])
    assert abs(noisy.units_per_rate.value - 163) < 3 * noisy.units_per_rate.sigma + 1.0


def test_the_flight_home_steers_toward_home_at_a_steady_pace_through_each_props_curve() -> None:
    """Displaced 0.3 m along the body's x and yawed 20 degrees: every pair pushes back, no
    faster than the flight's pace, and a prop with a deadband is asked past it."""
    from protocol.vehicle import Calibration
    from station.identify.homing import MAX_SPEED, home_commands
    from station.planning import se3
    from station.planning.prop_specs import PropSpec

    home = np.eye(4)
    here = se3.from_gamma(np.array([0, 0, np.radians(20), 0.3, 0, 0]))
    calibration = Calibration()
    ideal = home_commands(here, home, calibration, [None] * 6)
    twist = np.array(calibration.twist_from_speeds(ideal))
    assert twist[2] < 0 and twist[3] < 0  # yawing back, and surging back
    way_home = se3.log(np.linalg.inv(here) @ home)  # the screw that ends at home
    cosine = twist @ way_home / np.linalg.norm(twist) / np.linalg.norm(way_home)
    assert cosine > 0.999 and np.abs(twist[3:]).max() <= MAX_SPEED * 1.05
    banded = home_commands(here, home, calibration, [None] * 4 + [PropSpec(deadband=5)] * 2)
    assert [abs(c) for c in banded[4:]] == [abs(c) + 5 for c in ideal[4:]]
    assert home_commands(home, home, calibration, [None] * 6) == (0,) * 6
