"""From a script to the vehicle's 8-bit prop commands, and what the 8 bits cost.

Prop speeds are sum_j u_j(t) * speeds_per_unit[j] (the pair mixing of docs/protocol.md, or a lone
prop's own thrust). A script that needs more than -128..127 is refused, naming the prop,
the time and the command, or stretched: for a drift-free system, running the same path
c times slower (u(t/c)/c on [0, c t_f]) reaches exactly the same X(t_f).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from protocol.vehicle import COMMAND_MAX, COMMAND_MIN, Calibration

from . import se3
from .authority import Authority
from .errors import PlanningError
from .flow import exact_flow
from .script import MotionScript
from .se3 import Array

CHECK_RATE_HZ = 1000.0


def prop_speeds(
    script: MotionScript, authority: Authority, t: Array, calibration: Calibration | None = None
) -> Array:
    """(len(t), 6) prop speeds in command units, unrounded."""
    return script.controls(t) @ authority.speeds_per_unit(calibration)


def _dense_times(script: MotionScript) -> Array:
    n = max(2, math.ceil(script.t_f * CHECK_RATE_HZ))
    t = np.linspace(0.0, script.t_f, n, endpoint=False)
    return np.unique(np.concatenate([t, np.array(script.breaks[:-1])]))


@dataclass(frozen=True)
class CommandRange:
    low: float
    high: float
    prop: int  # the prop nearest its limit
    time: float  # when
    peak: float  # the command it needs there

    @property
    def fits(self) -> bool:
        return self.low > COMMAND_MIN - 0.5 and self.high < COMMAND_MAX + 0.5

    @property
    def stretch_needed(self) -> float:
        """The factor on t_f that brings the peak command inside -128..127."""
        limit = COMMAND_MAX if self.peak > 0 else -COMMAND_MIN
        return max(1.0, abs(self.peak) / limit)


def command_range(
    script: MotionScript, authority: Authority, calibration: Calibration | None = None
) -> CommandRange:
    t = _dense_times(script)
    s = prop_speeds(script, authority, t, calibration)
    # how far each sample is past its own limit, as a fraction of that limit
    over = np.where(s > 0, s / COMMAND_MAX, -s / -COMMAND_MIN)
    i, j = np.unravel_index(int(np.argmax(over)), over.shape)
    return CommandRange(float(s.min()), float(s.max()), int(j) + 1, float(t[i]), float(s[i, j]))


def require_fits(
    script: MotionScript, authority: Authority, calibration: Calibration | None = None
) -> CommandRange:
    r = command_range(script, authority, calibration)
    if not r.fits:
        raise PlanningError(
            f"{script.name}: saturates prop {r.prop} at t = {r.time:.2f} s, where it needs "
            f"command {r.peak:.0f} (limit {COMMAND_MIN}..{COMMAND_MAX}); use --stretch "
            f"(t_f x {r.stretch_needed:.3f}) or a smaller target"
        )
    return r


def stretch(script: MotionScript, factor: float) -> MotionScript:
    """The same path `factor` times slower: same X(t_f), controls divided by factor."""
    if factor <= 0:
        raise PlanningError("stretch factor must be positive")
    terms = tuple(
        replace(
            t, t0=t.t0 * factor, t1=t.t1 * factor, origin=t.origin * factor, scale=t.scale / factor
        )
        for t in script.terms
    )
    params = {
        k: (
            v * factor
            if k == "T" or (k.startswith(("t", "s")) and k[1:].isdigit())
            else v / factor
            if k == "omega"
            else v
        )
        for k, v in script.params.items()
    }
    total = float(script.params.get("stretch", 1.0)) * factor  # stretched before: compound
    base = script.name.split(" (stretched x")[0]
    return replace(
        script,
        terms=terms,
        t_f=script.t_f * factor,
        omega=script.omega / factor,
        params=params | {"stretch": total},
        name=f"{base} (stretched x{total:.3g})",
    )


def stretch_to_fit(
    script: MotionScript, authority: Authority, calibration: Calibration | None = None
) -> MotionScript:
    r = command_range(script, authority, calibration)
    if r.fits:
        return script
    return stretch(script, r.stretch_needed * 1.0001)


def to_commands(speeds: Array) -> Array:
    """Prop speeds (rows in time) as the 8-bit commands that ask for them: rounded with
    error feedback (first-order noise shaping), saturated.

    Each command is the step of the rounded running sum, so the sum of the commands never
    strays more than half a unit from the sum of the speeds. Plain rounding of a slowly
    varying speed rounds the same way for seconds on end and the error adds up (a millimetre
    in a small Level 1 correction); here the error alternates tick to tick, and the props'
    lag filters it out. Saturation clips each command without winding the error up."""
    rows = np.asarray(speeds, dtype=float)
    if rows.ndim < 2:
        single: Array = np.clip(np.rint(rows), COMMAND_MIN, COMMAND_MAX).astype(int)
        return single
    rounded_sum = np.rint(np.cumsum(rows, axis=0))
    steps = np.diff(rounded_sum, axis=0, prepend=np.zeros((1, *rows.shape[1:])))
    commands: Array = np.clip(steps, COMMAND_MIN, COMMAND_MAX).astype(int)
    return commands


def held_speeds_gamma(
    speeds: Array,
    dt: float,
    calibration: Calibration | None = None,
    push: Sequence[float] | None = None,
) -> Array:
    """gamma of X after each row of prop speeds is held for dt in turn: the exact motion
    (with `push`, a constant body twist added to every row's)."""
    cal = calibration or Calibration()
    mixing = np.array([cal.twist_from_speeds(row.tolist()) for row in np.eye(6)])  # linear
    twist = np.asarray(speeds, dtype=float) @ mixing
    if push is not None:
        twist = twist + np.asarray(push, dtype=float)
    # a twist held constant over an interval: its Magnus series is the twist times dt alone
    # (every bracket is zero), so each interval's motion is exp(dt twist), exactly
    return se3.gamma(se3.product(se3.exp(dt * twist)))


def sample_commands(
    script: MotionScript,
    authority: Authority,
    rate_hz: float,
    calibration: Calibration | None = None,
) -> tuple[Array, Array]:
    """(times, commands): the 8-bit commands a station streams at rate_hz, each the value
    at the middle of its interval, held for the interval."""
    n = max(1, round(script.t_f * rate_hz))
    times = np.arange(n) / rate_hz
    return times, to_commands(prop_speeds(script, authority, times + 0.5 / rate_hz, calibration))


def quantization_error(
    script: MotionScript,
    authority: Authority,
    rate_hz: float,
    calibration: Calibration | None = None,
) -> float:
    """|gamma| difference between the 8-bit commands at rate_hz and the script's own flow."""
    _, commands = sample_commands(script, authority, rate_hz, calibration)
    g = held_speeds_gamma(commands, 1.0 / rate_hz, calibration)
    return float(np.linalg.norm(g - se3.gamma(exact_flow(script))))
