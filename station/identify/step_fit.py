"""A prop's response read from its STATUS speeds: delay, lag and gain each way, and the
deadband, each with its uncertainty. IO-free: time series in, figures out.

A step of the command at t0, from one steady speed to the next, is fitted by least squares
to the first-order response the station's prop model assumes,

    s(t) = s0                                       for t < t0 + d
    s(t) = S + (s0 - S) exp(-(t - t0 - d) / tau)    after,

for (d, tau, S). STATUS speeds are whole command units, so the residuals are at least the
rounding's (1/sqrt(12) of a unit); each figure's uncertainty is its standard error from the
fit's Jacobian, with the residuals' own spread.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

ROUNDING_SIGMA = 1 / math.sqrt(12)  # a whole-unit reading's error, at least


@dataclass(frozen=True, slots=True)
class Figure:
    """A measured value and its standard uncertainty."""

    value: float
    sigma: float

    def __str__(self) -> str:
        return f"{self.value:.4g} +- {self.sigma:.2g}"


@dataclass(frozen=True, slots=True)
class StepFit:
    delay: Figure  # s
    lag: Figure  # s
    start: float  # the speed before the step (command units)
    settled: Figure  # the speed it settles at
    residual_rms: float  # command units


def fit_step(
    t: Sequence[float],
    speed: Sequence[float],
    t0: float,
    t_end: float = math.inf,
    lag_guess: float = 0.3,
) -> StepFit:
    """The step of the command at `t0` (vehicle time), held until `t_end`, from the
    readings (t, speed) around it: those before t0 give the starting speed, those from t0
    to t_end the response."""
    times = np.asarray(t, dtype=float)
    speeds = np.asarray(speed, dtype=float)
    before = speeds[times < t0]
    start = float(np.median(before[-5:])) if len(before) else 0.0
    after = (times >= t0) & (times < t_end)
    ta, sa = times[after] - t0, speeds[after]
    if len(ta) < 5:
        raise ValueError(f"too few readings after the step at t={t0:.3f} s ({len(ta)})")
    final = float(np.median(sa[-5:]))

    def model(x: np.ndarray, tt: np.ndarray) -> np.ndarray:
        d, tau, settle = (float(v) for v in x)
        late = np.maximum(0.0, tt - d)
        out: np.ndarray = settle + (start - settle) * np.exp(-late / max(tau, 1e-6))
        return out

    def residuals(x: np.ndarray) -> np.ndarray:
        out: np.ndarray = model(x, ta) - sa
        return out

    span = float(ta[-1])
    best = None
    for d0 in (0.02, 0.1, 0.25):  # a few starts: the delay's kink makes the cost uneven
        x0 = np.array([d0, max(lag_guess, 0.02), final])
        fit = least_squares(
            residuals,
            x0,
            bounds=([0.0, 1e-4, -300.0], [span / 2, span, 300.0]),
            x_scale=[0.05, 0.1, 10.0],
        )
        if best is None or fit.cost < best.cost:
            best = fit
    assert best is not None
    n, k = len(ta), 3
    rms = math.sqrt(2 * best.cost / n)
    sigma2 = max(2 * best.cost / max(1, n - k), ROUNDING_SIGMA**2)
    jac = best.jac
    try:
        cov = np.linalg.inv(jac.T @ jac) * sigma2
        errors = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        errors = np.full(3, math.inf)
    d, tau, settle = best.x
    return StepFit(
        delay=Figure(float(d), float(errors[0])),
        lag=Figure(float(tau), float(errors[1])),
        start=start,
        settled=Figure(float(settle), float(errors[2])),
        residual_rms=rms,
    )


def deadband(commands: Sequence[int], speeds: Sequence[float], moving: float = 0.5) -> Figure:
    """The deadband from a staircase of growing commands (one direction), each held until
    the prop settled: the largest command that turned nothing. Its uncertainty is the
    staircase's step: the true edge lies between that command and the next."""
    last_still = 0
    step = 1.0
    pairs = sorted(zip((abs(c) for c in commands), (abs(s) for s in speeds), strict=True))
    for i, (command, speed) in enumerate(pairs):
        if speed < moving:
            last_still = command
            if i + 1 < len(pairs):
                step = float(pairs[i + 1][0] - command)
        else:
            break
    return Figure(float(last_still), step / math.sqrt(12))


def gain(settled: Figure, command: int, band: Figure) -> Figure:
    """Speed per command unit beyond the deadband: settled / (|command| - deadband)."""
    beyond = abs(command) - band.value
    if beyond <= 0:
        raise ValueError(f"command {command} is inside the deadband ({band.value:g})")
    value = abs(settled.value) / beyond
    sigma = value * math.hypot(settled.sigma / max(abs(settled.value), 1e-9), band.sigma / beyond)
    return Figure(value, sigma)
