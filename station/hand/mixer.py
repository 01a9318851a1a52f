"""Body rates to the six 8-bit prop commands: the spec's pair mixing and calibration (or a
measured vehicle profile's), with the mix kept when a demand is more than 8 bits carry."""

from __future__ import annotations

import numpy as np

from protocol.vehicle import COMMAND_MAX, COMMAND_MIN, N_PAIRS, Calibration

from ..planning.prop_specs import VehicleProfile
from ..planning.se3 import Array


class Mixer:
    """`calibration`: the vehicle's units per rad/s and per m/s (its HELLO_ACK's, or the
    profile's where it measured them); `profile`: each prop's curve and deadband, inverted
    so that a prop's speed is what the mix asks."""

    def __init__(self, calibration: Calibration, profile: VehicleProfile | None = None) -> None:
        if profile is not None and profile.rot_units_per_rad_s and profile.trans_units_per_m_s:
            calibration = Calibration(profile.rot_units_per_rad_s, profile.trans_units_per_m_s)
        self.calibration = calibration
        self.profile = profile

    def top(self, rotation: bool) -> float:
        """The fastest one axis goes with 8 bits to itself (rad/s or m/s)."""
        cal = self.calibration
        return COMMAND_MAX / (cal.rot_units_per_rad_s if rotation else cal.trans_units_per_m_s)

    def speeds(self, twist: Array) -> Array:
        """Prop speeds (command units) for a body twist, by the pair mixing."""
        return np.array(self.calibration.speeds_from_twist(twist.tolist()))

    def commands(self, speeds: Array, prop_ok: int) -> tuple[tuple[float, ...], float]:
        """The commands for `speeds` (unrounded: the stream rounds each and carries what
        the rounding left into the next, so that a slow demand is not lost to the 8 bits'
        steps), and the share of the demand kept: all of it when it fits in 8 bits, else
        the whole demand scaled down until it does (never one prop clipped alone, which
        would turn a yaw into a yaw and a sway). A prop of a pair that is not whole is left
        at zero."""
        s = np.array(speeds, dtype=float)
        for pair in range(N_PAIRS):
            if not (prop_ok >> (2 * pair) & 1 and prop_ok >> (2 * pair + 1) & 1):
                s[2 * pair : 2 * pair + 2] = 0.0
        commands = self._curve(s)
        if _over(commands) <= 1.0:
            return tuple(float(v) for v in commands), 1.0
        if self.profile is None:
            kept = 1.0 / _over(s)
        else:  # a measured curve is not linear: the largest share that fits, by bisection
            low, high = 0.0, 1.0
            for _ in range(30):
                mid = 0.5 * (low + high)
                low, high = (mid, high) if _over(self._curve(mid * s)) <= 1.0 else (low, mid)
            kept = low
        return tuple(float(v) for v in self._curve(kept * s)), kept

    def _curve(self, speeds: Array) -> Array:
        """The commands that hold these speeds: the profile's curves inverted, or as they
        are for ideal props."""
        if self.profile is None:
            return speeds
        return np.array(
            [
                float(spec.command_for(np.array(v)))
                for spec, v in zip(self.profile.props, speeds, strict=True)
            ]
        )


def _over(commands: Array) -> float:
    """How many times 8 bits the largest command is (1 or less: it fits)."""
    return max(float(commands.max()) / COMMAND_MAX, float(commands.min()) / COMMAND_MIN, 0.0)
