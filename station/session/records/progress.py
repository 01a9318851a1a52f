"""A snapshot of where a session is, for the operator's view and telemetry.csv."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import protocol as p

from ...planning.authority import Authority


@dataclass(frozen=True, slots=True)
class SessionProgress:
    authority: Authority
    maneuvers: int = 0  # in the session
    maneuver_index: int = 0  # the one under way, from 1
    activity: str = "starting"  # the phase, and the script being flown
    legs: int = 0  # in all its maneuvers
    legs_done: int = 0
    flight: tuple[float, float] | None = None  # (vehicle start, t_f) of the flight under way
    target: np.ndarray | None = None  # the maneuver's target, a world pose
    prop_ok: int = p.ALL_PROPS_OK
