"""Each prop as it really responds: its own transport delay, its own lag and gain forward
and in reverse, a deadband, and a command-to-speed curve that saturates. The paper's tank
vehicle had all of these and knew none of them; the emulator's default is the ideal prop
every station assumes (one lag, one delay, speed = command).

A profile file (TOML) gives the defaults for every prop at the top and any prop's own
values under [prop.N]:

    delay = 0.1            # s, rounded to whole ticks
    lag = 0.3              # s, both ways (or lag_forward, lag_reverse)
    gain = 1.0             # speed per command unit, both ways (or gain_forward, gain_reverse)
    deadband = 0           # |command| at or below this turns nothing
    saturation = 127       # the speed the curve approaches (command units); none: linear

    [prop.3]
    gain_reverse = 0.7
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from protocol.vehicle import COMMAND_MAX, N_PROPS
from scamp_cli.toml_files import read_toml

MAX_SECONDS = 3600.0


class ProfileError(ValueError):
    """A profile that names a key it does not know, or a value out of range."""


@dataclass(frozen=True, slots=True)
class PropResponse:
    """One prop: speed (command units) = the curve of its command, delayed, through a
    first-order lag whose time constant is the forward or the reverse one by the sign of
    the speed it is heading for."""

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
            if not 0 <= value <= MAX_SECONDS:
                raise ProfileError(f"{name} = {value!r}: must be 0..{MAX_SECONDS:g} s")
        for name in ("gain_forward", "gain_reverse"):
            value = getattr(self, name)
            if not 0 <= value <= 10:
                raise ProfileError(f"{name} = {value!r}: must be 0..10")
        if not 0 <= self.deadband < COMMAND_MAX:
            raise ProfileError(f"deadband = {self.deadband!r}: must be 0..{COMMAND_MAX - 1}")
        if self.saturation is not None and not 0 < self.saturation <= 10 * COMMAND_MAX:
            raise ProfileError(f"saturation = {self.saturation!r}: must be positive")

    def steady_speed(self, command: float) -> float:
        """The speed a command holds the prop at once the lag has settled."""
        size = abs(command)
        if size <= self.deadband:
            return 0.0
        gain = self.gain_forward if command > 0 else self.gain_reverse
        speed = gain * (size - self.deadband)
        if self.saturation is not None:
            speed = self.saturation * math.tanh(speed / self.saturation)
        return speed if command > 0 else -speed

    @property
    def ideal(self) -> bool:
        """Speed = command, one lag both ways: the model every station starts from."""
        return (
            self.lag_forward_s == self.lag_reverse_s
            and self.gain_forward == self.gain_reverse == 1.0
            and self.deadband == 0
            and self.saturation is None
        )


# a profile file's keys -> the PropResponse fields each sets
_KEYS: dict[str, tuple[str, ...]] = {
    "delay": ("delay_s",),
    "lag": ("lag_forward_s", "lag_reverse_s"),
    "lag_forward": ("lag_forward_s",),
    "lag_reverse": ("lag_reverse_s",),
    "gain": ("gain_forward", "gain_reverse"),
    "gain_forward": ("gain_forward",),
    "gain_reverse": ("gain_reverse",),
    "deadband": ("deadband",),
    "saturation": ("saturation",),
}


def _apply(base: PropResponse, table: Mapping[str, Any], where: str) -> PropResponse:
    changes: dict[str, float] = {}
    for key, value in table.items():
        if key not in _KEYS:
            raise ProfileError(f"{where}{key}: not a prop key (known: {', '.join(_KEYS)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ProfileError(f"{where}{key}: must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ProfileError(f"{where}{key}: must be a finite number, got {value!r}")
        for name in _KEYS[key]:
            changes[name] = float(value)
    try:
        return replace(base, **changes)
    except ProfileError as err:
        raise ProfileError(f"{where}{err}") from None


@dataclass(frozen=True, slots=True)
class PropProfile:
    props: tuple[PropResponse, ...]

    def __post_init__(self) -> None:
        if len(self.props) != N_PROPS:
            raise ProfileError(f"a profile has {N_PROPS} props, got {len(self.props)}")

    @classmethod
    def uniform(cls, lag_s: float, delay_s: float) -> PropProfile:
        """Every prop the same, ideal: `--lag` and `--delay` as they always were."""
        one = PropResponse(delay_s=delay_s, lag_forward_s=lag_s, lag_reverse_s=lag_s)
        return cls((one,) * N_PROPS)

    @classmethod
    def from_tables(cls, data: Mapping[str, Any], base: PropResponse) -> PropProfile:
        top = {k: v for k, v in data.items() if k != "prop"}
        default = _apply(base, top, "")
        props = [default] * N_PROPS
        per_prop = data.get("prop", {})
        if not isinstance(per_prop, Mapping):
            raise ProfileError("prop: must be tables [prop.1] .. [prop.6]")
        for name, table in per_prop.items():
            if name not in {str(n) for n in range(1, N_PROPS + 1)}:
                raise ProfileError(f"prop.{name}: props are numbered 1..{N_PROPS}")
            if not isinstance(table, Mapping):
                raise ProfileError(f"prop.{name}: must be a table")
            props[int(name) - 1] = _apply(default, table, f"prop.{name}.")
        return cls(tuple(props))

    @classmethod
    def load(cls, path: Path, base: PropResponse) -> PropProfile:
        data = read_toml(path, "a profile", ProfileError)
        try:
            return cls.from_tables(data, base)
        except ProfileError as err:
            raise ProfileError(f"{path}: {err}") from None

    def with_changes(self, prop: int, key: str, value: float) -> PropProfile:
        """`--prop N:KEY=VALUE`: one prop's one key changed."""
        if not 1 <= prop <= N_PROPS:
            raise ProfileError(f"--prop {prop}: props are numbered 1..{N_PROPS}")
        props = list(self.props)
        props[prop - 1] = _apply(props[prop - 1], {key: value}, f"--prop {prop}:")
        return replace(self, props=tuple(props))

    def as_tables(self) -> dict[str, Any]:
        """The profile as a profile file's tables, every prop in full."""
        out: dict[str, Any] = {"prop": {}}
        for n, prop in enumerate(self.props, 1):
            table = {}
            for f in fields(prop):
                value = getattr(prop, f.name)
                if value is not None:
                    table[f.name.removesuffix("_s")] = value
            out["prop"][str(n)] = table
        return out
