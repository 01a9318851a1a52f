"""Each prop as the station believes it responds, prop by prop and each way: a transport
delay, a first-order lag forward and in reverse, a gain each way beyond a deadband, and a
curve that saturates. `scamp-station identify` measures these; a session reads them from
its `[vehicle] profile` (vehicle.toml, in the keys of a scamp-sim prop profile).

Written from what identify measures and docs/protocol.md's prop model; the emulator's own code is
not borrowed (the station may not import it)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from protocol.vehicle import COMMAND_MAX, N_PROPS
from scamp_cli.toml_files import read_toml

from .body_response import BodyResponse, BodyResponseError
from .se3 import Array

#: a vehicle profile's prop keys -> PropSpec fields
KEYS = {
    "delay": "delay_s",
    "lag_forward": "lag_forward_s",
    "lag_reverse": "lag_reverse_s",
    "gain_forward": "gain_forward",
    "gain_reverse": "gain_reverse",
    "deadband": "deadband",
    "saturation": "saturation",
}


class VehicleProfileError(ValueError):
    """A vehicle profile that cannot be read, names a key it does not know, or is out of
    range: one sentence naming the key."""


@dataclass(frozen=True, slots=True)
class PropSpec:
    delay_s: float = 0.1
    lag_forward_s: float = 0.3
    lag_reverse_s: float = 0.3
    gain_forward: float = 1.0
    gain_reverse: float = 1.0
    deadband: float = 0.0
    saturation: float | None = None

    def __post_init__(self) -> None:
        for name in ("delay_s", "lag_forward_s", "lag_reverse_s"):
            value = getattr(self, name)
            if not 0 <= value <= 10:
                raise VehicleProfileError(
                    f"{name.removesuffix('_s')}: must be 0..10 s, got {value!r}"
                )
        for name in ("gain_forward", "gain_reverse"):
            value = getattr(self, name)
            if not 0.05 <= value <= 10:
                raise VehicleProfileError(f"{name}: must be 0.05..10, got {value!r}")
        if not 0 <= self.deadband < COMMAND_MAX:
            raise VehicleProfileError(
                f"deadband: must be 0..{COMMAND_MAX - 1}, got {self.deadband!r}"
            )
        if self.saturation is not None and not 0 < self.saturation <= 10 * COMMAND_MAX:
            raise VehicleProfileError(f"saturation: must be positive, got {self.saturation!r}")

    @property
    def ideal(self) -> bool:
        return (
            self.lag_forward_s == self.lag_reverse_s
            and self.gain_forward == self.gain_reverse == 1.0
            and self.deadband == 0
            and self.saturation is None
        )

    def speed_of(self, command: Array) -> Array:
        """The steady speed each command holds the prop at (command units)."""
        c = np.asarray(command, dtype=float)
        size = np.maximum(np.abs(c) - self.deadband, 0.0)
        speed = np.where(c > 0, self.gain_forward, self.gain_reverse) * size
        if self.saturation is not None:
            speed = self.saturation * np.tanh(speed / self.saturation)
        out: Array = np.sign(c) * speed
        return out

    def command_for(self, speed: Array) -> Array:
        """The command (a real number, before rounding) that holds each speed: the curve's
        inverse. A speed beyond the saturation is asked of the curve's last 1%."""
        s = np.asarray(speed, dtype=float)
        size = np.abs(s)
        if self.saturation is not None:
            size = self.saturation * np.arctanh(np.minimum(size / self.saturation, 0.99))
        gain = np.where(s > 0, self.gain_forward, self.gain_reverse)
        command = np.where(size > 0, size / gain + self.deadband, 0.0)
        out: Array = np.sign(s) * command
        return out


@dataclass(frozen=True, slots=True)
class VehicleProfile:
    """Six PropSpecs, and the Figure-11 calibration the profile measured (command units
    per rad/s and per m/s, the mean over the pairs; None where it has none), for the record:
    the station's plans take prop speed to body rate as the vehicle reports it."""

    props: tuple[PropSpec, ...]
    rot_units_per_rad_s: float | None = None
    trans_units_per_m_s: float | None = None
    source: str = ""
    #: [response]: the vehicle as a body in water (body_response.py), where measured
    response: BodyResponse | None = None

    @classmethod
    def from_tables(cls, data: Mapping[str, Any], source: str = "") -> VehicleProfile:
        per_prop = data.get("prop")
        if not isinstance(per_prop, Mapping):
            raise VehicleProfileError(f"{source}: prop: needs tables [prop.1] .. [prop.{N_PROPS}]")
        props = []
        for n in range(1, N_PROPS + 1):
            table = per_prop.get(str(n))
            if not isinstance(table, Mapping):
                raise VehicleProfileError(f"{source}: prop.{n}: missing (each prop its own table)")
            props.append(_spec(table, f"{source}: prop.{n}."))
        rot, trans = _calibration(data.get("calibration", {}), source)
        response = None
        if "response" in data:
            table = data["response"]
            if not isinstance(table, Mapping):
                raise VehicleProfileError(f"{source}: response: must be a table")
            try:
                response = BodyResponse.from_table(table)
            except BodyResponseError as err:
                raise VehicleProfileError(f"{source}: {err}") from None
        return cls(tuple(props), rot, trans, source, response)

    @classmethod
    def load(cls, path: Path) -> VehicleProfile:
        data = read_toml(path, "a profile", VehicleProfileError)
        return cls.from_tables(data, str(path.resolve()))

    @property
    def max_delay_s(self) -> float:
        return max(p.delay_s for p in self.props)

    @property
    def max_lag_s(self) -> float:
        return max(max(p.lag_forward_s, p.lag_reverse_s) for p in self.props)

    def describe(self) -> str:
        """One line: the delays, lags and gains' ranges."""

        def span(values: list[float], unit: str = "") -> str:
            lo, hi = min(values), max(values)
            return (
                f"{lo:.3g}{unit}"
                if math.isclose(lo, hi, rel_tol=0.01, abs_tol=1e-9)
                else f"{lo:.3g}..{hi:.3g}{unit}"
            )

        ps = self.props
        return (
            f"delay {span([p.delay_s for p in ps], ' s')}, lag "
            f"{span([p.lag_forward_s for p in ps] + [p.lag_reverse_s for p in ps], ' s')}, gain "
            f"{span([p.gain_forward for p in ps] + [p.gain_reverse for p in ps])}, deadband "
            f"{span([p.deadband for p in ps])}"
        )


def _spec(table: Mapping[str, Any], where: str) -> PropSpec:
    values: dict[str, float] = {}
    for key, value in table.items():
        if key not in KEYS:
            raise VehicleProfileError(f"{where}{key}: not a prop key (known: {', '.join(KEYS)})")
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise VehicleProfileError(f"{where}{key}: must be a finite number, got {value!r}")
        values[KEYS[key]] = float(value)
    try:
        return PropSpec(**values)
    except VehicleProfileError as err:
        raise VehicleProfileError(f"{where}{err}") from None


def _calibration(table: object, source: str) -> tuple[float | None, float | None]:
    """The mean over the pairs of what identify measured, of the pairs whose line was
    straight where any was (a pendulum bends the roll and pitch pairs' lines)."""
    if not isinstance(table, Mapping) or not table:
        return None, None
    rot: list[float] = []
    trans: list[float] = []
    pairs = [pair for pair in table.values() if isinstance(pair, Mapping)]
    for kind, out in (("rot", rot), ("trans", trans)):
        key = f"{kind}_units_per_{'rad_s' if kind == 'rot' else 'm_s'}"
        measured = [pair for pair in pairs if isinstance(pair.get(key), (int, float))]
        straight = [pair for pair in measured if pair.get(f"{kind}_straight") is True]
        out.extend(float(pair[key]) for pair in straight or measured)
    for name, values in (("rot_units_per_rad_s", rot), ("trans_units_per_m_s", trans)):
        if any(not v > 0 for v in values):
            raise VehicleProfileError(f"{source}: calibration: {name} must be positive")
    return (float(np.mean(rot)) if rot else None, float(np.mean(trans)) if trans else None)
