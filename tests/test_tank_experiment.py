"""The paper's tank experiment (Section 6, eq. 12) streamed into the emulator's firmware loop.

Roll and pitch pairs only: eps u1 = a1 w sin(w t) on [0, t3], eps u2 = a2 w sin(w (t - t1))
on [t1, t2], with |a1| = |a2| = 0.4, w = pi/4, t1 = 2, t2 = 52, t3 = 58.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

import protocol as p
from protocol.vehicle import Calibration, clamp_command
from tests.emulator_helpers import VirtualStation

W, T1, T2, T3 = math.pi / 4, 2.0, 52.0, 58.0
RATE = 50


def body_rates(t: float, a1: float, a2: float) -> tuple[float, float]:
    roll = a1 * W * math.sin(W * t) if t <= T3 else 0.0
    pitch = a2 * W * math.sin(W * (t - T1)) if T1 <= t <= T2 else 0.0
    return roll, pitch


def commands(a1: float, a2: float) -> list[tuple[int, ...]]:
    """8-bit commands at 50 Hz, each the twist at the middle of its tick, through the mixing."""
    cal = Calibration()
    out = []
    for k in range(round(T3 * RATE)):
        roll, pitch = body_rates((k + 0.5) / RATE, a1, a2)
        speeds = cal.speeds_from_twist((roll, pitch, 0, 0, 0, 0))
        out.append(tuple(clamp_command(s) for s in speeds))
    return out


def hat(twist) -> np.ndarray:
    wx, wy, wz, vx, vy, vz = twist
    return np.array([[0, -wz, wy, vx], [wz, 0, -wx, vy], [-wy, wx, 0, vz], [0, 0, 0, 0]])


def exact_product(cmds: list[tuple[int, ...]]) -> np.ndarray:
    """X = prod exp(dt * twist_k): an integration of the same commands written independently."""
    cal = Calibration()
    x = np.eye(4)
    for c in cmds:
        x = x @ expm(hat(cal.twist_from_speeds(c)) / RATE)
    return x


def yaw_of(rotation: np.ndarray) -> float:
    """The paper's gamma_3: R = e^{g1 A1} e^{g2 A2} e^{g3 A3}, i.e. intrinsic X-Y-Z angles.

    Near 180 degrees a heading wraps (182 CCW reads as -178), and the script leaves ~23
    degrees of roll and pitch (M = 6.25 is not whole), so the Wei-Norman angle is the one
    that means what the paper's gamma_f3 = pi means.
    """
    return float(Rotation.from_matrix(rotation).as_euler("XYZ")[2])


def emulate(cmds, **config) -> tuple[VirtualStation, float]:
    """Stream the commands at 50 Hz; return the station and the unwrapped heading turned."""
    st = VirtualStation(**config)
    st.arm()
    headings = []
    for c in cmds:
        st.send(p.MotorCmd(c))
        st.emu.run_until(st.emu.time_s + 1.0 / RATE)
        headings.append(st.emu.body.yaw())
    st.send(p.MotorCmd((0,) * 6))
    st.run(3.0)
    turned = float(np.unwrap(headings)[-1] - headings[0])
    return st, math.degrees(turned)


def emulator_rotation(st: VirtualStation) -> np.ndarray:
    w, x, y, z = st.emu.body.attitude
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def continuous_yaw(a1: float, a2: float) -> float:
    """Exact flow of the continuous script (no quantisation), for the paper's ~173 degrees."""

    def f(t, y):
        r = y.reshape(3, 3)
        roll, pitch = body_rates(t, a1, a2)
        return (r @ hat((roll, pitch, 0, 0, 0, 0))[:3, :3]).ravel()

    sol = solve_ivp(
        f, (0, T3), np.eye(3).ravel(), rtol=1e-11, atol=1e-12, max_step=0.05, t_eval=[T3]
    )
    return yaw_of(sol.y[:, -1].reshape(3, 3))


IDEAL = {"lag_s": 0.0, "delay_s": 0.0, "pendulum_tau_s": 0.0}


@pytest.mark.parametrize("sign", [1, -1], ids=["ccw", "cw"])
def test_tank_experiment_yaw_matches_exact_integration(sign: int) -> None:
    a1, a2 = 0.4, 0.4 * sign
    cmds = commands(a1, a2)
    st, turned = emulate(cmds, **IDEAL)
    yaw_emulated = math.degrees(yaw_of(emulator_rotation(st)))
    yaw_exact = math.degrees(yaw_of(exact_product(cmds)[:3, :3]))
    yaw_script = math.degrees(continuous_yaw(a1, a2))
    print(
        f"\nyaw: emulator {yaw_emulated:.3f}, exact product {yaw_exact:.3f}, "
        f"continuous script {yaw_script:.3f} degrees (gamma_3); heading turned {turned:.1f}"
    )
    assert yaw_emulated == pytest.approx(yaw_exact, abs=3.0)
    assert yaw_emulated == pytest.approx(yaw_exact, abs=1e-6)  # in fact to rounding
    assert abs(yaw_script) == pytest.approx(173, abs=2)  # O(eps^2) short of 180
    assert abs(yaw_emulated - yaw_script) < 3.0  # 8-bit quantisation costs little
    # a1 a2 > 0: counter-clockwise seen from above (z up), all the way round
    assert math.copysign(1, yaw_emulated) == sign
    assert math.copysign(1, turned) == sign and abs(turned) > 170


def test_tank_experiment_with_default_lag_and_delay_yaws_less() -> None:
    cmds = commands(0.4, 0.4)
    ideal = math.degrees(yaw_of(emulator_rotation(emulate(cmds, **IDEAL)[0])))
    lagged, _ = emulate(cmds, pendulum_tau_s=0.0)  # default lag 0.3 s, delay 0.1 s
    yaw_lagged = math.degrees(yaw_of(emulator_rotation(lagged)))
    print(f"\nyaw with default lag and delay: {yaw_lagged:.1f} degrees (ideal {ideal:.1f})")
    assert 0 < yaw_lagged < ideal
