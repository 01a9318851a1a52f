"""The station's model of the vehicle's props: transport delay and first-order lag.

Two uses: pre-compensating a script's commands so that the prop speeds follow the script
(c(t) = s(t) + tau s'(t), the inverse of the lag; the delay only shifts the whole motion
later, which leaves the end pose as it is, so the station just waits it out), and predicting
the motion that uncompensated commands give (to check a run against what the planner
expects). Written from SPEC.md's description; it does not borrow the emulator's code.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from protocol.vehicle import COMMAND_MAX, COMMAND_MIN, Calibration

from . import se3
from .authority import Authority
from .commands import held_speeds_gamma, prop_speeds, stretch, to_commands
from .script import MotionScript
from .se3 import Array


@dataclass(frozen=True)
class PropModel:
    lag_s: float = 0.0
    delay_s: float = 0.0

    #: lag time constants the props take to spin down to nothing worth counting (e^-5)
    SETTLE_TAUS = 5.0

    @property
    def settle_s(self) -> float:
        """Vehicle seconds for the props to spin down once the commands stop."""
        return self.delay_s + self.SETTLE_TAUS * self.lag_s

    def commands(
        self,
        script: MotionScript,
        authority: Authority,
        rate_hz: float,
        calibration: Calibration | None = None,
        compensate: bool = True,
    ) -> Array:
        """(n, 6) int commands at rate_hz over the script (each held for 1/rate_hz)."""
        return to_commands(self.raw_commands(script, authority, rate_hz, calibration, compensate))

    def raw_commands(
        self,
        script: MotionScript,
        authority: Authority,
        rate_hz: float,
        calibration: Calibration | None = None,
        compensate: bool = True,
    ) -> Array:
        """The commands before rounding and saturation."""
        n = max(1, round(script.t_f * rate_hz))
        mid: Array = (np.arange(n, dtype=float) + 0.5) / rate_hz
        speeds = prop_speeds(script, authority, mid, calibration)
        if compensate and self.lag_s > 0:
            h = 0.25 / rate_hz
            ds = (
                prop_speeds(script, authority, mid + h, calibration)
                - prop_speeds(script, authority, mid - h, calibration)
            ) / (2 * h)
            speeds = speeds + self.lag_s * ds
        return speeds

    def speeds(self, commands: Array, rate_hz: float, substeps: int = 8) -> tuple[Array, Array]:
        """Prop speeds on a grid of substeps per command: (times, speeds (n*substeps, 6))."""
        dt = 1.0 / (rate_hz * substeps)
        delay_n = round(self.delay_s * rate_hz)
        held = np.repeat(np.vstack([np.zeros((delay_n, 6)), commands]), substeps, axis=0)
        # imported here: scipy.signal takes most of a second to import, and only the
        # planning worker gets this far (the station's own process never does)
        from scipy.signal import lfilter

        decay = math.exp(-dt / self.lag_s) if self.lag_s > 0 else 0.0
        # y[n] = decay * y[n-1] + (1 - decay) * c[n]: the exact lag over each substep
        out: Array = lfilter([1.0 - decay], [1.0, -decay], held.astype(float), axis=0)
        times: Array = (np.arange(len(held), dtype=float) + 1) * dt
        return times, out

    def predicted_gamma(
        self,
        commands: Array,
        rate_hz: float,
        calibration: Calibration | None = None,
        settle_s: float = 0.0,
        substeps: int = 8,
    ) -> Array:
        """gamma of X at the end of the commands (plus settle_s of zeros), through the props."""
        extra = np.zeros((round(settle_s * rate_hz), 6), dtype=int)
        _, s = self.speeds(np.vstack([commands, extra]), rate_hz, substeps)
        return held_speeds_gamma(s, 1.0 / (rate_hz * substeps), calibration)


@dataclass(frozen=True)
class VehiclePlan:
    """A script as the vehicle will get it: its commands and where they are predicted to go."""

    script: MotionScript
    commands: Array
    predicted_gamma: Array
    predicted_error: float  # |log(X_goal^-1 X_predicted)|
    iterations: int


def predicted_miss(goal: Array, predicted_gamma: Array) -> float:
    """How far a predicted end point lands from the goal pose: |log(X_goal^-1 X_predicted)|."""
    return float(np.linalg.norm(se3.log(np.linalg.inv(goal) @ se3.from_gamma(predicted_gamma))))


def fit_and_predict(
    make_script: Callable[[Array], tuple[MotionScript, Authority]],
    gamma_goal: Array,
    props: PropModel,
    rate_hz: float,
    calibration: Calibration | None = None,
    compensate: bool = True,
    iterations: int = 4,
    tol: float = 1e-5,
) -> VehiclePlan:
    """Plan, map to 8-bit commands (stretched until the compensated commands fit), predict
    the end point through the props, and aim past the predicted miss (X_aim <- X_aim
    X_pred^-1 X_goal) for a few rounds: the 8 bits and the lag are then planned for, not
    left to Level 1. Keeps the round that is predicted to land closest."""
    goal = se3.from_gamma(gamma_goal)
    aim = np.asarray(gamma_goal, dtype=float)
    best: VehiclePlan | None = None
    settle = props.settle_s
    for k in range(1, iterations + 1):
        script, authority = make_script(aim)
        raw = props.raw_commands(script, authority, rate_hz, calibration, compensate)
        peak = max(float(raw.max()) / COMMAND_MAX, float(raw.min()) / COMMAND_MIN)
        if peak > 1.0:
            script = stretch(script, peak * 1.02)
        cmds = props.commands(script, authority, rate_hz, calibration, compensate)
        pred = props.predicted_gamma(cmds, rate_hz, calibration, settle_s=settle)
        miss = predicted_miss(goal, pred)
        if best is None or miss < best.predicted_error:
            best = VehiclePlan(script, cmds, pred, miss, k)
        if miss < tol:
            break
        aim = se3.gamma(se3.from_gamma(aim) @ np.linalg.inv(se3.from_gamma(pred)) @ goal)
    assert best is not None
    return best
