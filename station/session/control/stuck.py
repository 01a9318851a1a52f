"""A prop that failed but still spins (STUCK at a speed other than 0): the constant push it
gives the vehicle, in words. The planner's motion scripts are drift-free, so no script of
the authority left can be planned around such a push; the session says so and stops,
instead of flying scripts that the push carries off course."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from protocol.vehicle import Calibration

ROTATIONS = ("roll", "pitch", "yaw")  # about b1, b2, b3
TRANSLATIONS = ("surge", "sway", "heave")  # along b1, b2, b3
STILL_UNITS = 1  # a failed prop reading less than this (command units) has stopped


def stuck_push(
    speeds: Sequence[int], failed: Iterable[int], calibration: Calibration
) -> str | None:
    """'prop 5 is stuck at 20 units: yaw 0.061 rad/s, sway 0.020 m/s', or None when every
    failed prop (1-based) has stopped."""
    stuck = [i for i in failed if abs(speeds[i - 1]) >= STILL_UNITS]
    if not stuck:
        return None
    alone = [speeds[i - 1] if i in stuck else 0 for i in range(1, 7)]
    twist = calibration.twist_from_speeds(alone)
    parts = [f"{name} {twist[k]:+.3f} rad/s" for k, name in enumerate(ROTATIONS) if twist[k]]
    parts += [
        f"{name} {twist[3 + k]:+.3f} m/s" for k, name in enumerate(TRANSLATIONS) if twist[3 + k]
    ]
    props = ", ".join(f"prop {i} is stuck at {speeds[i - 1]} units" for i in stuck)
    return f"{props}: a constant push of {', '.join(parts)}"
