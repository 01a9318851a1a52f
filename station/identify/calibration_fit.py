"""The paper's Figure 11, done by the station: constant commands on a pair, the rate each
gives measured from POSE, and a straight line through them. IO-free.

The paper counted rotations for 60 s at a few commands and drew one line: 163 units per
rad/s. Here each point is a rate from the POSEs of a steady stretch; the line is fitted by
least squares through the origin's neighbourhood (rate = a command + b), its slope given as
command units per unit of rate with its standard uncertainty, and each point's residual
kept, so that a curve that is not straight (a saturating prop) shows as a pattern in them.

A pendulum (the weight below the centre that keeps SCAMP upright) turns a roll or pitch back
toward level at a rate that grows with the tilt: over a measuring window the rate a pair
gives is its props' less the pendulum's mean righting rate there, which read pairs 1 and 2
at 203 units per rad/s for a vehicle of 163. Each such point comes with the tilt's mean
righting term over its window (from the same POSEs: the pendulum rights at sin(tilt)/tau),
and the line is fitted with it, rate = a command + b - k tilt_term, with k = 1/tau measured
alongside: the slope is then the props' alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .step_fit import Figure

GRID_S = 0.001  # the step on which a schedule's commands are passed through the props' lag
MODEL_SHARE = 0.2  # of the lag's correction to a command, taken as its uncertainty


def effective_commands(
    times: Sequence[float],
    levels: Sequence[float],
    windows: Sequence[tuple[float, float]],
    delay_s: float,
    lag_s: float,
) -> list[float]:
    """The command a pair's props stand at on average over each window, through their
    delay and first-order lag: `levels[i]` is commanded from `times[i]` to `times[i + 1]`.
    Six lags after a change leave 0.25% of it unsettled, twice that after a reversal: a
    bias of 0.1% on the slope, 36 times the uncertainty of a noiseless fit. This model
    runs in continuous time where a vehicle steps its props at its ticks: the correction it
    makes is good to about a tenth (MODEL_SHARE is what the fit's uncertainty allows)."""
    from ..planning.lag_filter import first_order_lag

    grid = np.arange(times[0], times[-1], GRID_S)
    which = np.clip(np.searchsorted(times, grid - delay_s, side="right") - 1, 0, None)
    held = np.where(grid - delay_s >= times[0], np.asarray(levels, dtype=float)[which], 0.0)
    speed = first_order_lag(held, math.exp(-GRID_S / lag_s)) if lag_s > 0 else held
    out = []
    for t0, t1 in windows:
        inside = (grid >= t0) & (grid <= t1)
        out.append(float(speed[inside].mean()))
    return out


@dataclass(frozen=True, slots=True)
class LineFit:
    units_per_rate: Figure  # command units per rad/s (or per m/s)
    intercept: Figure  # rate at command 0
    commands: tuple[float, ...]
    rates: tuple[float, ...]
    residuals: tuple[float, ...]  # rate - line, for each point
    righting_per_s: Figure | None = None  # the pendulum's 1/tau, where it was fitted

    @property
    def straight(self) -> bool:
        """No point further off the line than three times the residuals' own spread would
        put it, nor than 2% of the largest rate."""
        r = np.abs(np.asarray(self.residuals))
        scale = max(abs(v) for v in self.rates) if self.rates else 1.0
        return bool(r.max() <= max(0.02 * scale, 1e-12)) if len(r) else True


def fit_line(
    commands: Sequence[float],
    rates: Sequence[float],
    tilts: Sequence[float] | None = None,
    command_sigmas: Sequence[float] | None = None,
) -> LineFit:
    """rate = a command + b, or with `tilts` (each point's mean pendulum term over its
    window, sin(tilt) about the pair's axis) rate = a command + b - k tilt, k >= 0 the
    pendulum's righting rate per unit of it (1/tau). `command_sigmas`: each command's own
    uncertainty, which the residuals of a noiseless vehicle do not show (a bias common to
    every point), added to their spread."""
    c = np.asarray(commands, dtype=float)
    w = np.asarray(rates, dtype=float)
    columns = [c, np.ones_like(c)]
    if tilts is not None:
        columns.append(-np.asarray(tilts, dtype=float))
    if len(c) < len(columns) + 1:
        raise ValueError(f"a line needs {len(columns) + 1} points or more, got {len(c)}")
    design = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(design, w, rcond=None)
    a, b = float(coef[0]), float(coef[1])
    residuals = w - design @ coef
    dof = max(1, len(c) - len(columns))
    s2 = float(residuals @ residuals) / dof
    if command_sigmas is not None:
        s2 += float(np.mean((coef[0] * np.asarray(command_sigmas, dtype=float)) ** 2))
    try:
        cov = np.linalg.inv(design.T @ design) * s2
    except np.linalg.LinAlgError:  # the tilts move with the commands: nothing to separate
        cov = np.full((len(columns), len(columns)), math.inf)
    sa, sb = math.sqrt(max(cov[0, 0], 0.0)), math.sqrt(max(cov[1, 1], 0.0))
    if a == 0:
        raise ValueError("the rates do not grow with the command: no calibration")
    units = 1.0 / a
    righting = Figure(float(coef[2]), math.sqrt(max(cov[2, 2], 0.0))) if tilts is not None else None
    return LineFit(
        units_per_rate=Figure(float(units), float(abs(units) * sa / abs(a))),
        intercept=Figure(float(b), sb),
        commands=tuple(float(v) for v in c),
        rates=tuple(float(v) for v in w),
        residuals=tuple(float(v) for v in residuals),
        righting_per_s=righting,
    )
