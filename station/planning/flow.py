"""The exact flow X(t_f) of dX/dt = X * twist(t), integrated on the group.

Sixth-order Magnus steps (three Gauss points; Blanes, Casas and Ros 2000), aligned to every
break of the controls, each step's exponential in closed form, and the product of all steps
by pairwise reduction: the whole flow is a handful of vectorised numpy calls. The scheme is
written for Y' = A Y; here Y = X^-1 obeys Y' = (-U) Y, so each step is exp(-Omega(-U)).
At the paper's step sizes (0.02 s, omega = pi) it agrees with a 40x finer run to 1e-12.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from . import se3
from .script import MotionScript
from .se3 import Array

DEFAULT_MAX_STEP = 0.02
_G = np.sqrt(15.0) / 10.0  # Gauss points at h (1/2 - G), h/2, h (1/2 + G)


@dataclass(frozen=True)
class FlowGrid:
    """Step sizes and the two Gauss times of every step, for one script's breaks."""

    h: Array
    t_gauss: Array  # (3 * n,): every step's first Gauss point, then the middles, then the last
    t_start: Array

    @classmethod
    def for_breaks(cls, breaks: list[float], max_step: float) -> FlowGrid:
        starts, steps = [], []
        for a, b in itertools.pairwise(breaks):
            if b - a <= 1e-12:
                continue
            n = max(1, int(np.ceil((b - a) / max_step - 1e-9)))
            h = (b - a) / n
            starts.append(a + h * np.arange(n))
            steps.append(np.full(n, h))
        t0 = np.concatenate(starts) if starts else np.zeros(0)
        h_all = np.concatenate(steps) if steps else np.zeros(0)
        mid = t0 + h_all / 2
        return cls(h_all, np.concatenate([mid - _G * h_all, mid, mid + _G * h_all]), t0)


def magnus_steps(u: Array, h: Array) -> Array:
    """Each step's Omega (for X' = X U) from the twists at its three Gauss points."""
    n = len(h)
    a1, a2, a3 = -u[..., :n, :], -u[..., n : 2 * n, :], -u[..., 2 * n :, :]
    hh = h[:, None]
    b1 = hh * a2
    b2 = (np.sqrt(15.0) / 3.0) * hh * (a3 - a1)
    b3 = (10.0 / 3.0) * hh * (a3 - 2.0 * a2 + a1)
    c1 = se3.bracket(b1, b2)
    c2 = -se3.bracket(b1, 2.0 * b3 + c1) / 60.0
    omega = b1 + b3 / 12.0 + se3.bracket(-20.0 * b1 - b3 + c1, b2 + c2) / 240.0
    return -omega


def flow_of_twists(u: Array, h: Array) -> Array:
    """The product of every step's exponential: u holds the twists at all Gauss points
    (shape (3 n, 6), or a stack of such, (..., 3 n, 6), for as many flows at once)."""
    return se3.product(se3.exp(magnus_steps(u, h)))


class ScriptFlow:
    """The end point of a script as a function of its amplitudes, for planning and Newton."""

    def __init__(self, script: MotionScript, max_step: float = DEFAULT_MAX_STEP) -> None:
        self.script = script
        self.grid = FlowGrid.for_breaks(script.breaks, max_step)
        self.basis, self.dirs = script.design(self.grid.t_gauss)
        self.drift = None if script.drift is None else np.asarray(script.drift, dtype=float)

    def end(self, amplitudes: Array | None = None) -> Array:
        a = self.script.amplitude_vector() if amplitudes is None else amplitudes
        twists = self.basis @ (a[:, None] * self.dirs)
        if self.drift is not None:
            twists = twists + self.drift
        return flow_of_twists(twists, self.grid.h)

    def ends(self, amplitudes: Array) -> Array:
        """X(t_f) for each row of amplitudes, (k, m) -> (k, 4, 4), in one pass: the same
        arithmetic as `end` row by row (a Jacobian's columns, say), batched."""
        twists = self.basis @ (amplitudes[:, :, None] * self.dirs)
        if self.drift is not None:
            twists = twists + self.drift
        return flow_of_twists(twists, self.grid.h)

    def gamma_end(self, amplitudes: Array | None = None) -> Array:
        return se3.gamma(self.end(amplitudes))


def exact_flow(script: MotionScript, max_step: float = DEFAULT_MAX_STEP) -> Array:
    """X(t_f) from X(0) = I."""
    return ScriptFlow(script, max_step).end()


def trajectory(script: MotionScript, times: Array, max_step: float = DEFAULT_MAX_STEP) -> Array:
    """gamma(t) at the given times (for plots): the flow up to each time, on the group."""
    out = []
    x = np.eye(4)
    t_prev = 0.0
    for t in np.asarray(times, dtype=float):
        breaks = [b for b in script.breaks if t_prev < b < t]
        grid = FlowGrid.for_breaks([t_prev, *breaks, t], max_step)
        if len(grid.h):
            x = x @ flow_of_twists(script.twist(grid.t_gauss), grid.h)
        out.append(se3.gamma(x))
        t_prev = t
    return np.array(out)
