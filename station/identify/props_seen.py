"""The props as a session saw them: one delay and one lag fitted to what the vehicle's
STATUS said its props did under the commands the station sent, to hold against what the
session file declares. (The paper's tank vehicle was flown on a belief nobody checked; a
vehicle whose props have no lag made the bundled tank experiment miss its own forecast by
8 degrees, with nothing to say why.) With a vehicle profile, the same fit for each prop
alone, through its declared curve, held against its own declared delay and lags. IO-free;
it needs scipy.optimize, and runs in the planning worker."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..planning.lag_filter import first_order_lag_at

GRID_S = 0.005  # the simulation's step
MIN_MOVING = 5.0  # command units: a flight that never commanded more has nothing to fit
LAG_AT_BOUND_S = 0.005  # a lag fitted this small sits at its bound (0): the props follow
#: at once, and the lag's uncertainty (the fit's slope there is flat) means nothing
MAX_SIGMA_S = {"delay": 0.1, "lag": 0.5}  # past these a fit cannot tell the figure
#: command units: a fit whose residual is this small explains every STATUS exactly (whole
#: units of speed carry 0.29 of rounding alone): no other start can do better
EXACT_RMS = 0.05


@dataclass(frozen=True, slots=True)
class PropsSeen:
    delay_s: float
    delay_sigma: float
    lag_s: float
    lag_sigma: float
    residual_rms: float  # command units
    statuses: int

    def disagrees(self, delay_s: float, lag_s: float, lag_high_s: float | None = None) -> bool:
        """Off by more than the fit's reach and than what matters to a script: 20%, and
        50 ms of lag or two 20 ms ticks of delay (the delay through the link is the
        vehicle's plus up to a tick to its next one). A prop whose lag differs by direction
        (lag_s forward, lag_high_s the other way, either order) shows one lag in between:
        off is outside that range."""
        low, high = sorted((lag_s, lag_s if lag_high_s is None else lag_high_s))
        at_bound = self.lag_s < LAG_AT_BOUND_S
        lag_reach = 0.0 if at_bound or not math.isfinite(self.lag_sigma) else 3 * self.lag_sigma
        delay_reach = 3 * self.delay_sigma if math.isfinite(self.delay_sigma) else 0.0
        lag_off = self.lag_s < low - max(0.05, 0.2 * low, lag_reach) or self.lag_s > high + max(
            0.05, 0.2 * high, lag_reach
        )
        delay_off = abs(self.delay_s - delay_s) > max(0.04, 0.2 * delay_s, delay_reach)
        return lag_off or delay_off

    def cannot_tell(self) -> str | None:
        """Why this fit cannot tell the delay or the lag (its uncertainty unbounded, or
        larger than the figure could matter by), or None where it can. A lag at its bound
        (0) is told: the props follow at once."""
        why = []
        for name, value, sigma in (
            ("delay", self.delay_s, self.delay_sigma),
            ("lag", self.lag_s, self.lag_sigma),
        ):
            if name == "lag" and value < LAG_AT_BOUND_S:
                continue
            if not math.isfinite(sigma) or sigma > MAX_SIGMA_S[name]:
                spread = "unbounded" if not math.isfinite(sigma) else f"+- {sigma:.2g} s"
                why.append(f"the {name} ({value:.2f} s, {spread})")
        if not why:
            return None
        return (
            f"the props' fit to {self.statuses} STATUS cannot tell {' or '.join(why)}: the "
            "commands this session sent hold too steady, or change too slowly against the "
            "STATUS period, to separate a delay from a lag; scamp-station identify measures "
            "them with steps"
        )

    def prop_line(self, prop: int, delay_s: float, lag_s: float, lag_reverse_s: float) -> str:
        """What one prop showed against its line in the vehicle profile (prop 1-based)."""
        lags = f"{lag_s:g} s" if lag_s == lag_reverse_s else f"{lag_s:g} / {lag_reverse_s:g} s"
        return (
            f"prop {prop} responds with lag {self.lag_s:.2f} s and delay {self.delay_s:.2f} s "
            f"(fitted to {self.statuses} STATUS), not the lag {lags} and delay {delay_s:g} s "
            "of its profile"
        )

    def line(self, delay_s: float, lag_s: float) -> str:
        return (
            f"the props respond with lag {self.lag_s:.2f} s and delay {self.delay_s:.2f} s "
            f"(fitted to {self.statuses} STATUS), not the lag {lag_s:g} s and delay "
            f"{delay_s:g} s the session declares ([vehicle] lag, delay): its forecasts are off "
            "by that; scamp-station identify measures the vehicle"
        )


def load_the_props_fit() -> None:
    """Import what the fit needs (scipy.optimize: 0.6 s), ahead of the fit, where there is
    time for it."""
    import scipy.optimize  # noqa: F401


def props_seen(
    command_t: list[float],
    commands: list[tuple[int, ...]],
    status_t: list[float],
    speeds: list[tuple[int, ...]],
    healthy: list[int] | None = None,
) -> PropsSeen | None:
    """The delay and lag that best turn the commands sent (at command_t, vehicle time)
    into the speeds STATUS reported (at status_t), every prop alike, counting only the
    props each STATUS calls healthy (`healthy`: its prop_ok bits; a DEAD or STUCK prop
    does not follow its commands); None when the flight gives nothing to fit."""
    return _fit(command_t, commands, status_t, speeds, healthy, None, None)


def props_seen_each(
    command_t: list[float],
    commands: list[tuple[int, ...]],
    status_t: list[float],
    speeds: list[tuple[int, ...]],
    healthy: list[int] | None,
    curves: Sequence[Callable[[np.ndarray], np.ndarray]],
) -> tuple[PropsSeen | None, ...]:
    """The same fit for each prop alone, its commands passed through its declared curve
    first (`curves[i]`: command to steady speed, its gains and deadband), so that what is
    left to fit is its own delay and lag; None for a prop the flight hardly moved."""
    return tuple(
        _fit(command_t, commands, status_t, speeds, healthy, i, curve)
        for i, curve in enumerate(curves)
    )


def _delayed_and_lagged(held: np.ndarray, at: np.ndarray, shift: float, lag: float) -> np.ndarray:
    """The held commands (a row a grid sample, from rest before the first) delayed by
    `shift` samples with linear interpolation, so that the fit sees the delay move the
    prediction smoothly, not in grid steps, then through the lag, at the samples `at`.

    The filter is linear and starts from rest, so delaying its input delays its output:
    the delayed input, (1 - f) of the commands s samples back and f of them s + 1 back,
    gives (1 - f) and f of the lagged commands there, and the lag runs once, on the
    commands as held. (The interpolation takes nothing from before the first sample, so
    the first sample's share (1 - f) at sample s is taken back out: its impulse response.)"""
    decay = math.exp(-GRID_S / lag) if lag > 1e-4 else 0.0
    s = math.floor(shift)
    f = shift - s
    back, further = at - s, at - s - 1
    reach = np.concatenate([back, further])
    lagged = first_order_lag_at(held, decay, np.clip(reach, 0, None))
    lagged[reach < 0] = 0.0
    out: np.ndarray = (1.0 - f) * lagged[: len(at)] + f * lagged[len(at) :]
    if f > 0.0:
        after = back >= 0
        response = (1.0 - decay) * decay ** back[after].astype(float)
        out[after] -= (1.0 - f) * response[:, None] * held[0]
    return out


def _fit(
    command_t: list[float],
    commands: list[tuple[int, ...]],
    status_t: list[float],
    speeds: list[tuple[int, ...]],
    healthy: list[int] | None,
    prop: int | None,
    curve: Callable[[np.ndarray], np.ndarray] | None,
) -> PropsSeen | None:
    """props_seen over every prop (`prop` None) or over one, through `curve` if given."""
    from scipy.optimize import least_squares

    if len(command_t) < 10 or len(status_t) < 20:
        return None
    ct = np.asarray(command_t, dtype=float)
    cu = np.asarray(commands, dtype=float)
    st = np.asarray(status_t, dtype=float)
    sv = np.asarray(speeds, dtype=float)
    bits = np.asarray(healthy if healthy is not None else [0x3F] * len(st), dtype=int)
    mask = ((bits[:, None] >> np.arange(sv.shape[1])) & 1).astype(float)
    if prop is not None:
        cu, sv, mask = cu[:, prop : prop + 1], sv[:, prop : prop + 1], mask[:, prop : prop + 1]
    if curve is not None:
        cu = curve(cu)
    if np.abs(cu).max() < MIN_MOVING:
        return None
    inside = (st > ct[0]) & (st <= ct[-1] + 2.0)
    st, sv, mask = st[inside], sv[inside], mask[inside]
    if len(st) < 20 or mask.sum() < 20:
        return None
    grid = np.arange(ct[0], st[-1] + GRID_S, GRID_S)
    # the commands as held, on the grid
    k = np.searchsorted(ct, grid, side="right") - 1
    held = np.where(k[:, None] >= 0, cu[np.clip(k, 0, None)], 0.0)
    at = np.clip(np.searchsorted(grid, st) - 1, 0, len(grid) - 1)  # each STATUS's sample

    def predicted(x: np.ndarray) -> np.ndarray:
        return _delayed_and_lagged(held, at, float(x[0]) / GRID_S, float(x[1]))

    def residuals(x: np.ndarray) -> np.ndarray:
        out: np.ndarray = ((predicted(x) - sv) * mask).ravel()
        return out

    n = max(1, int(mask.sum()))
    best = None
    for lag0 in (0.05, 0.3, 0.8):
        fit = least_squares(
            residuals,
            np.array([0.1, lag0]),
            bounds=([0.0, 0.0], [1.0, 5.0]),
            x_scale=[0.05, 0.1],
            diff_step=[1e-3, 1e-3],
        )
        if best is None or fit.cost < best.cost:
            best = fit
        if math.sqrt(2 * best.cost / n) < EXACT_RMS:
            # props with no lag follow integer commands to the unit: the fit is exact, and
            # the true delay sits on a kink of the interpolation, where each start takes
            # its 200 evaluations to settle (3 s each); the others cannot do better
            break
    assert best is not None
    sigma2 = max(2 * best.cost / max(1, n - 2), 1 / 12)
    try:
        cov = np.linalg.inv(best.jac.T @ best.jac) * sigma2
        errors = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        errors = np.full(2, math.inf)
    return PropsSeen(
        delay_s=float(best.x[0]),
        delay_sigma=float(errors[0]),
        lag_s=float(best.x[1]),
        lag_sigma=float(errors[1]),
        residual_rms=math.sqrt(2 * best.cost / n),
        statuses=len(st),
    )
