"""The input layer: what a pilot's hands say, as a stream of typed events.

Each axis of the two sticks is a fraction of its top rate, -1..1: the translation stick
pushes surge, sway and heave, the rotation stick roll, pitch and yaw. Every input device
(keys, a gamepad, a file of timed stick states) is an adapter that puts these events on one
queue; nothing after it knows which device it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..planning.axes import AXES, ROTATION_AXES
from ..planning.se3 import Array


def axis_unit(axis: str) -> str:
    return "deg/s" if axis in ROTATION_AXES else "mm/s"


def in_axis_units(axis: str, value: float) -> float:
    """A rate in rad/s or m/s, as shown: deg/s or mm/s."""
    return math.degrees(value) if axis in ROTATION_AXES else 1000.0 * value


@dataclass(frozen=True, slots=True)
class Sticks:
    """Both sticks at one moment: each axis a fraction -1..1 of its top rate."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    surge: float = 0.0
    sway: float = 0.0
    heave: float = 0.0

    def __post_init__(self) -> None:
        for axis in AXES:
            value = getattr(self, axis)
            if not math.isfinite(value):
                raise ValueError(f"stick {axis}: {value} is not a number")
            object.__setattr__(self, axis, min(1.0, max(-1.0, float(value))))

    @property
    def centred(self) -> bool:
        return not any(self.fractions())

    def fractions(self) -> Array:
        """The six fractions in twist order (roll, pitch, yaw, surge, sway, heave)."""
        return np.array([getattr(self, axis) for axis in AXES])


CENTRED = Sticks()


@dataclass(frozen=True, slots=True)
class AllStop:
    """Escape: every command to zero at once, a bracket cycle abandoned where it is."""


@dataclass(frozen=True, slots=True)
class Quit:
    """The pilot is done: centre, zero, disarm, write the folder."""


@dataclass(frozen=True, slots=True)
class InputLost:
    """The input device went away (a gamepad unplugged, the screen gone): the commands stop
    at once and the watchdog is no longer fed."""

    why: str


PilotInput = Sticks | AllStop | Quit | InputLost


class KeySticks:
    """Sticks moved by key presses: each press one step of rate along its axis, up to the
    axis's top; space centres both sticks."""

    def __init__(self, steps: int = 5) -> None:
        if steps < 1:
            raise ValueError("a stick needs at least one step")
        self.steps = steps
        self._at = dict.fromkeys(AXES, 0)

    def press(self, axis: str, direction: int) -> Sticks:
        """One step of `axis` in `direction` (+1 or -1); the sticks after it."""
        if axis not in self._at:
            raise ValueError(f"no axis {axis!r}")
        self._at[axis] = max(-self.steps, min(self.steps, self._at[axis] + direction))
        return self.sticks()

    def centre(self) -> Sticks:
        self._at = dict.fromkeys(AXES, 0)
        return CENTRED

    def sticks(self) -> Sticks:
        return Sticks(**{axis: n / self.steps for axis, n in self._at.items()})
