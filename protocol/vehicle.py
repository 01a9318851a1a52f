"""The vehicle geometry and units that docs/protocol.md fixes for both ends of the link.

Body axes b1 (roll), b2 (pitch), b3 (yaw). Pair k = (prop 2k-1 "a", prop 2k "b"):
run opposed it rotates about b_k, run together it translates along TRANSLATION_AXIS[k].
Body velocity is the paper's twist (Omega1, Omega2, Omega3, v1, v2, v3), i.e. the
coefficients of A1..A6.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

N_PROPS = 6
N_PAIRS = 3
COMMAND_MIN = -128
COMMAND_MAX = 127

DEFAULT_ROT_UNITS_PER_RAD_S = 163  # the paper's calibration (Section 6)
DEFAULT_TRANS_UNITS_PER_M_S = 500
DEFAULT_TICK_HZ = 50
DEFAULT_WATCHDOG_MS = 500
DEFAULT_BAUD = 9600
BITS_PER_BYTE = 10  # 8N1

#: pair k (0-based) rotates about ROTATION_AXIS[k] and translates along TRANSLATION_AXIS[k]
ROTATION_AXIS = (0, 1, 2)
TRANSLATION_AXIS = (2, 0, 1)


def line_rate_bytes_per_s(baud: int) -> float:
    """Bytes per second one direction of an 8N1 line carries."""
    return baud / BITS_PER_BYTE


@dataclass(frozen=True, slots=True)
class Calibration:
    """Command units per unit of body velocity, as HELLO_ACK reports them."""

    rot_units_per_rad_s: float = DEFAULT_ROT_UNITS_PER_RAD_S
    trans_units_per_m_s: float = DEFAULT_TRANS_UNITS_PER_M_S

    def twist_from_speeds(self, speeds: Sequence[float]) -> tuple[float, ...]:
        """Steady body twist (Omega1..3 rad/s, v1..3 m/s) from six prop speeds in command units."""
        twist = [0.0] * 6
        for k in range(N_PAIRS):
            a, b = speeds[2 * k], speeds[2 * k + 1]
            twist[ROTATION_AXIS[k]] = (a - b) / (2.0 * self.rot_units_per_rad_s)
            twist[3 + TRANSLATION_AXIS[k]] = (a + b) / (2.0 * self.trans_units_per_m_s)
        return tuple(twist)

    def speeds_from_twist(self, twist: Sequence[float]) -> tuple[float, ...]:
        """Six prop speeds (command units, unrounded) that give a body twist: the pair mixing."""
        if len(twist) != 6:
            raise ValueError(f"a twist has 6 components, got {len(twist)}")
        speeds = [0.0] * N_PROPS
        for k in range(N_PAIRS):
            rot = twist[ROTATION_AXIS[k]] * self.rot_units_per_rad_s
            trans = twist[3 + TRANSLATION_AXIS[k]] * self.trans_units_per_m_s
            speeds[2 * k] = trans + rot
            speeds[2 * k + 1] = trans - rot
        return tuple(speeds)


def clamp_command(value: float) -> int:
    """Round to the nearest 8-bit command and saturate to -128..127."""
    v = round(value)
    return COMMAND_MIN if v < COMMAND_MIN else COMMAND_MAX if v > COMMAND_MAX else v
