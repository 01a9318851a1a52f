"""A body in water, measured through the link: the station's model of its response
(planning/body_response.py) fitted to what POSE said while the Figure-11 experiments flew.

Each of those experiments holds a pair opposed or together at a few commands each way for
a few seconds. On the paper's kinematic vehicle the pose follows the props' speeds at once;
on a body it lags them by its inertia, the pendulum rights roll and pitch, an accelerating
hull tilts (the swing) and a turning pair twists the body about its own thrust axis (its
reaction). Every figure of the model is fitted at once (scipy's least_squares) to every
POSE of the six experiments, each flown from rest through the props as identify measured
them; the kinematics are fitted to the same POSEs as the alternative, and the body is kept
only where it explains them far better. A figure the experiments leave loose (its standard
error above half its value) is named: the profile says what it could not separate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from protocol.vehicle import Calibration

from ..planning import se3
from ..planning.actuators import BODY_SUBSTEPS, PropModel, mixing_matrix
from ..planning.body_response import BodyResponse, BodyResponseError
from ..planning.se3 import Array

RATE_HZ = 50.0  # the firmware's tick: commands held a tick each, as the vehicle takes them
TRANSLATION_WEIGHT = 10.0  # a residual of 1 cm counts as one of 0.1 rad (5.7 degrees)
BODY_MARGIN = 10.0  # the body is kept where its fit's cost is this many times below the kinematics'
#: the fit's bound on its rounds (each a Jacobian of 14 flights' worth): the scamp body's
#: converges in 9; a vehicle the model cannot explain stops here rather than search for minutes
MAX_EVALUATIONS = 30
RUNAWAY = 10.0  # each residual of a trial under which the body runs away
LOOSE_SHARE = 0.5  # a figure whose standard error is above this share of it is not separated
#: the kinematics already follow the translation flights' POSEs within this share of the
#: distance they flew (both RMS): the vehicle answers as the paper's, and no body is fitted.
#: Measured: a body in water 110 % (the scamp body); a kinematic vehicle 0.2 % (its props as
#: the spec has them), 2.2 % (lag 0.6 s, delay 0.2 s: what the lag's model leaves)
KINEMATIC_SHARE = 0.1
#: the figures fitted, in the parameter vector's order (inertia lengths by their logarithm)
NAMES = (
    *(f"inertia_length[{j}]" for j in range(6)),
    "linear[0]",
    "linear[1]",
    "righting",
    "swing[0]",
    "swing[1]",
    "reaction[0]",
    "reaction[1]",
    "reaction[2]",
)
START = np.array([0.0] * 6 + [0.5, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
LOW = np.array([math.log(0.02)] * 6 + [0.0, 0.0, 0.0, -5.0, -5.0, -0.5, -0.5, -0.5])
HIGH = np.array([math.log(100.0)] * 6 + [100.0, 100.0, 100.0, 5.0, 5.0, 0.5, 0.5, 0.5])


@dataclass(frozen=True)
class Flown:
    """One experiment as flown: the commands a tick each from its start (n, 6), and each
    POSE's time from the start with the pose relative to the first (the vehicle at rest)."""

    commands: Array
    pose_times: Array
    poses: Array  # (m, 4, 4)
    translation: bool = False  # a pair pushed together (a translation), not opposed


@dataclass(frozen=True)
class ResponseFit:
    """The response fitted, each figure's standard error, and how well each model explains
    the POSEs (half the sum of squared residuals: radians, and centimetres as tenths)."""

    response: BodyResponse
    sigma: tuple[float, ...]  # in NAMES' order, in the figures' own units
    cost_body: float
    cost_kinematic: float

    @property
    def is_body(self) -> bool:
        """The vehicle answers as a body in water, not as the paper's kinematics."""
        return self.cost_body * BODY_MARGIN < self.cost_kinematic

    def values(self) -> tuple[float, ...]:
        r = self.response
        return (*r.inertia_length, r.linear[0], r.linear[1], r.righting, *r.swing, *r.reaction)

    def loose(self) -> list[str]:
        """The figures the experiments could not separate (standard error above half the
        figure, or a figure with nothing to show it)."""
        return [
            name
            for name, value, sigma in zip(NAMES, self.values(), self.sigma, strict=True)
            if not math.isfinite(sigma) or sigma > LOOSE_SHARE * abs(value)
        ]


def _response(theta: Array) -> BodyResponse:
    return BodyResponse(
        tuple(float(v) for v in np.exp(theta[:6])),  # type: ignore[arg-type]
        (float(theta[6]), float(theta[7]), 0.0, 0.0, 0.0, 0.0),
        float(theta[8]),
        (float(theta[9]), float(theta[10])),
        (float(theta[11]), float(theta[12]), float(theta[13])),
    )


def _path(twists: Array) -> Array:
    """(n + 1, 4, 4) poses from rest after each of (n, 6) twists held a tick."""
    steps = se3.exp(twists / RATE_HZ)
    out = np.empty((len(steps) + 1, 4, 4))
    x = np.eye(4)
    out[0] = x
    for i, step in enumerate(steps):
        x = x @ step
        out[i + 1] = x
    return out


def _misses(path: Array, flown: Flown) -> Array:
    """Each POSE's rotation vector and (weighted) position from where `path` had the vehicle."""
    from scipy.spatial.transform import Rotation

    at = np.clip(np.round(flown.pose_times * RATE_HZ).astype(int), 0, len(path) - 1)
    predicted = path[at]
    turn = np.transpose(predicted[:, :3, :3], (0, 2, 1)) @ flown.poses[:, :3, :3]
    rotation = Rotation.from_matrix(turn).as_rotvec()
    position = (flown.poses[:, :3, 3] - predicted[:, :3, 3]) * TRANSLATION_WEIGHT
    out: Array = np.concatenate([rotation, position], axis=1).ravel()
    return out


def kinematic_share(flights: Sequence[Flown], kinematic_misses: Sequence[Array]) -> float:
    """How far the translation flights' POSEs are from where the paper's kinematics put
    the vehicle (`kinematic_misses`, each flight's `_misses`), as a share of how far they
    flew (both RMS)."""
    pairs = [(f, m) for f, m in zip(flights, kinematic_misses, strict=True) if f.translation]
    if not pairs:
        return 0.0
    metres = np.concatenate([m.reshape(-1, 6)[:, 3:] for _, m in pairs]) / TRANSLATION_WEIGHT
    flown = np.concatenate([f.poses[:, :3, 3] for f, _ in pairs])
    miss = float(np.sqrt(np.mean(np.sum(metres**2, axis=1))))
    distance = float(np.sqrt(np.mean(np.sum(flown**2, axis=1))))
    return miss / distance if distance > 0 else 0.0


def fit_response(
    flights: Sequence[Flown], props: PropModel, calibration: Calibration
) -> ResponseFit | None:
    """The body's response fitted to the flights (each flown from rest through `props`),
    and the kinematics' cost on the same POSEs; None where the kinematics already follow
    the translation flights within KINEMATIC_SHARE (nothing for a body to explain)."""
    from scipy.optimize import least_squares

    dt = 1.0 / (RATE_HZ * BODY_SUBSTEPS)
    speeds = [props.speeds(f.commands, RATE_HZ, BODY_SUBSTEPS)[1] for f in flights]
    # the kinematics: each tick's mean prop speed held through the pair mixing
    mixing = mixing_matrix(calibration)
    kinematic_misses = [
        _misses(_path(s.reshape(-1, BODY_SUBSTEPS, 6).mean(axis=1) @ mixing), f)
        for s, f in zip(speeds, flights, strict=True)
    ]
    if kinematic_share(flights, kinematic_misses) <= KINEMATIC_SHARE:
        return None
    total = sum(6 * len(f.pose_times) for f in flights)

    def residuals(theta: Array) -> Array:
        # a trial figure may make the body run away (its twists overflow): that trial
        # is as far off as a residual can be, not an error of the fit
        try:
            response = _response(theta)
            with np.errstate(over="ignore", invalid="ignore"):
                parts = [
                    _misses(_path(response.twists(s, dt, calibration, BODY_SUBSTEPS)), f)
                    for s, f in zip(speeds, flights, strict=True)
                ]
        except (BodyResponseError, ValueError, OverflowError):
            return np.full(total, RUNAWAY)
        out = np.concatenate(parts)
        return out if np.all(np.isfinite(out)) else np.full(total, RUNAWAY)

    kinematic = np.concatenate(kinematic_misses)
    result = least_squares(
        residuals, START, bounds=(LOW, HIGH), x_scale="jac", max_nfev=MAX_EVALUATIONS
    )
    theta = result.x
    dof = max(1, total - len(theta))
    variance = 2.0 * float(result.cost) / dof
    try:
        cov = np.linalg.inv(result.jac.T @ result.jac) * variance
        sigma_theta = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        sigma_theta = np.full(len(theta), math.inf)
    lengths = np.exp(theta[:6])
    sigma = (*(lengths * sigma_theta[:6]), *sigma_theta[6:])
    return ResponseFit(
        _response(theta),
        tuple(float(s) for s in sigma),
        float(result.cost),
        0.5 * float(kinematic @ kinematic),
    )
