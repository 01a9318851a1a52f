"""A prop that failed but still spins (STUCK at a speed other than 0): the constant push it
gives the vehicle, and how the station holds against it.

A pair pushes its rotation with the difference of its two props' speeds and its translation
with their sum. A stuck prop's healthy partner, held at the same speed, cancels the pair's
rotation exactly; what is left is a translation along the pair's axis, fixed in the body,
which the station flies against as it does a water current (measured while the props are
at rest, aimed against, fought by what the props left push and by brackets). A rotation
cannot be left so: the current's estimate and the aim know translations only, so a pair
with both props failed and spinning at different speeds stops the session."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from protocol.vehicle import N_PROPS, ROTATION_AXIS, Calibration

ROTATIONS = ("roll", "pitch", "yaw")  # about b1, b2, b3
TRANSLATIONS = ("surge", "sway", "heave")  # along b1, b2, b3
STILL_UNITS = 1  # a failed prop reading less than this (command units) has stopped


def _stuck(speeds: Sequence[int], failed: Iterable[int]) -> list[int]:
    """The failed props (1-based) that still spin."""
    return [i for i in failed if abs(speeds[i - 1]) >= STILL_UNITS]


def _partner(prop: int) -> int:
    """The other prop of prop's pair (1-based)."""
    return prop + 1 if prop % 2 else prop - 1


def _twist_words(twist: Sequence[float]) -> str:
    parts = [f"{name} {twist[k]:+.3f} rad/s" for k, name in enumerate(ROTATIONS) if twist[k]]
    parts += [
        f"{name} {twist[3 + k]:+.3f} m/s" for k, name in enumerate(TRANSLATIONS) if twist[3 + k]
    ]
    return ", ".join(parts)


def stuck_push(
    speeds: Sequence[int], failed: Iterable[int], calibration: Calibration
) -> str | None:
    """'prop 5 is stuck at 20 units: a constant push of yaw +0.061 rad/s, sway +0.020 m/s',
    or None when every failed prop (1-based) has stopped."""
    stuck = _stuck(speeds, failed)
    if not stuck:
        return None
    alone = [speeds[i - 1] if i in stuck else 0 for i in range(1, 7)]
    twist = calibration.twist_from_speeds(alone)
    props = ", ".join(f"prop {i} is stuck at {speeds[i - 1]} units" for i in stuck)
    return f"{props}: a constant push of {_twist_words(twist)}"


@dataclass(frozen=True, slots=True)
class HoldAgainst:
    """The props held against the stuck ones: `held` (1-based prop: speed in command units,
    the speed its stuck partner reads) and the push left, a body twist (rad/s, m/s) with
    no rotation in it."""

    stuck: dict[int, int]
    held: dict[int, int]
    left: tuple[float, ...]

    def speeds(self) -> tuple[float, ...]:
        """Each prop's speed at rest: the held ones at their partners', the rest at 0."""
        return tuple(float(self.held.get(i, 0)) for i in range(1, N_PROPS + 1))

    def resting(self) -> tuple[int, ...]:
        """What STATUS reads at rest: the stuck props at their speeds, the held at theirs."""
        both = {**self.stuck, **self.held}
        return tuple(both.get(i, 0) for i in range(1, N_PROPS + 1))

    def held_mask(self) -> int:
        """STATUS's prop_ok bits of the held props: busy, not free to fly scripts."""
        return sum(1 << (i - 1) for i in self.held)

    def line(self) -> str:
        """'prop 5 is stuck at 4 units: prop 6 held at 4 units against prop 5's yaw;
        left, a constant push of sway +0.008 m/s'."""
        stuck = ", ".join(f"prop {i} is stuck at {s} units" for i, s in self.stuck.items())
        held = ", ".join(
            f"prop {i} held at {s} units against prop {_partner(i)}'s "
            f"{ROTATIONS[ROTATION_AXIS[(i - 1) // 2]]}"
            for i, s in self.held.items()
        )
        left = _twist_words(self.left) or "nothing"
        return f"{stuck}{': ' + held if held else ''}; left, a constant push of {left}"


def hold_against(
    speeds: Sequence[int], prop_ok: int, calibration: Calibration
) -> HoldAgainst | str | None:
    """How to hold against the failed props that still spin (`speeds` read once the healthy
    ones have spun down; `prop_ok` STATUS's bits): None when none spins; a HoldAgainst; or,
    when a pair's rotation cannot be cancelled (both its props failed, spinning apart),
    why, in one line."""
    failed = [i for i in range(1, N_PROPS + 1) if not prop_ok >> (i - 1) & 1]
    stuck = _stuck(speeds, failed)
    if not stuck:
        return None
    held: dict[int, int] = {}
    for prop in stuck:
        partner = _partner(prop)
        if partner not in failed:
            held[partner] = speeds[prop - 1]
    rest = [0.0] * N_PROPS
    for i in stuck:
        rest[i - 1] = float(speeds[i - 1])
    for i, s in held.items():
        rest[i - 1] = float(s)
    left = calibration.twist_from_speeds(rest)
    if any(abs(w) > 1e-12 for w in left[:3]):
        push = stuck_push(speeds, failed, calibration)
        return (
            f"{push}: both props of its pair failed, so nothing cancels its "
            f"{_twist_words((*left[:3], 0.0, 0.0, 0.0))}, which no motion script of this "
            "station's is planned against (it flies against translations only)"
        )
    return HoldAgainst({i: speeds[i - 1] for i in stuck}, held, (0.0, 0.0, 0.0, *left[3:]))
