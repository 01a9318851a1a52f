"""Bracket assist: a direction the props left cannot push, flown by two they can.

When a pair of props is lost, its rotation and its translation go with it; each is still
the Lie bracket of two directions the props left push ([roll, pitch] is yaw: the paper's
tank experiment). The assist flies such a direction as a repeating cycle of those two: their
controls trace a cardioid, U(theta) = r (1 - cos theta) (cos theta, sin theta) in the plane
of their integrals. A cardioid starts and ends each cycle at rest (both controls and the
borrowed axes back where they were), so cycles follow one another without a jump in any
prop's speed, and the assist can stop at the end of any cycle. Over one cycle the vehicle
moves by about the loop's area, 1.5 pi r^2, along the bracket; the exact motion of a cycle
is computed here by integrating the body-frame flow, not taken from that approximation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from protocol.vehicle import COMMAND_MAX, N_PAIRS, ROTATION_AXIS, TRANSLATION_AXIS, Calibration

from . import se3
from .axes import AXES, ROTATION_AXES
from .se3 import Array

CYCLE_STEPS = 480  # integration steps of one cycle's exact flow
COMMAND_SHARE = 0.95  # of 8 bits a cycle may use at full stick (the rest: the leveling)
TABLE_POINTS = 33  # loop sizes tabulated between nothing and the largest


def pair_axes(pair: int) -> tuple[str, str]:
    """The rotation and the translation pair `pair` (0-based) pushes."""
    return AXES[ROTATION_AXIS[pair]], AXES[3 + TRANSLATION_AXIS[pair]]


def direct_axes(prop_ok: int) -> tuple[str, ...]:
    """The axes the healthy props push directly: those of the whole pairs (a lone prop of a
    broken pair is left at zero: alone it pushes a rotation and a translation at once)."""
    out: list[str] = []
    for pair in range(N_PAIRS):
        if prop_ok >> (2 * pair) & 1 and prop_ok >> (2 * pair + 1) & 1:
            out += pair_axes(pair)
    return tuple(a for a in AXES if a in out)


def _basis(axis: str) -> Array:
    out: Array = np.eye(6)[AXES.index(axis)]
    return out


@dataclass(frozen=True)
class Loop:
    """One cycle as flown: its size, which way round, and the constant rates added on the
    two borrowed axes that bring them back exactly where they were at its end."""

    r: float
    turn: float
    offset: tuple[float, float]
    rate: float  # along the assisted axis, per second of cycle (signed)


@dataclass(frozen=True)
class BracketCycle:
    """One lost direction flown as the bracket [first, second] of two the props push."""

    axis: str
    first: str
    second: str
    period_s: float
    lag_s: float
    calibration: Calibration

    @property
    def omega(self) -> float:
        return 2.0 * math.pi / self.period_s

    def controls(self, t: Array | float, loop: Loop) -> tuple[Array, Array]:
        """The twist the cycle asks at `t` seconds into it, and its time derivative (for the
        props' lag); t may be an array (then each is (n, 6))."""
        return self._controls(np.asarray(t, dtype=np.float64), loop.r, loop.turn, loop.offset)

    def _controls(
        self, t: Array, r: Array | float, turn: float, offset: tuple[float, float] | Array
    ) -> tuple[Array, Array]:
        w = self.omega
        th = w * t
        r = np.asarray(r, dtype=float)
        off = np.asarray(offset, dtype=float)
        u = np.zeros((*np.broadcast_shapes(th.shape, r.shape), 6))
        du = np.zeros_like(u)
        i, j = AXES.index(self.first), AXES.index(self.second)
        u[..., i] = r * w * (np.sin(2 * th) - np.sin(th)) + off[..., 0]
        u[..., j] = turn * r * w * (np.cos(th) - np.cos(2 * th)) + off[..., 1]
        du[..., i] = r * w * w * (2 * np.cos(2 * th) - np.cos(th))
        du[..., j] = turn * r * w * w * (2 * np.sin(2 * th) - np.sin(th))
        return u, du

    def _nets(self, r: Array, turn: float, offset: Array) -> Array:
        """The exact motion of cycles of sizes r (n,) with offsets (n, 2): each the log of
        where it ends, integrating X' = X xi(t), each step's exponential at its midpoint."""
        dt = self.period_s / CYCLE_STEPS
        t: Array = (np.arange(CYCLE_STEPS, dtype=np.float64) + 0.5) * dt
        u, _ = self._controls(t[None, :], r[:, None], turn, offset[:, None, :])
        ends = se3.product(se3.exp(u * dt))
        return np.array([se3.log(x) for x in ends])

    def _closed(self, r: Array, turn: float) -> tuple[Array, Array]:
        """Offsets that bring both borrowed axes back by a cycle's end (Newton on the exact
        flow), and the cycles' motion with them."""
        i, j = AXES.index(self.first), AXES.index(self.second)
        offset = np.zeros((len(r), 2))
        h = 1e-6
        for _ in range(3):
            nets = self._nets(r, turn, offset)
            miss = nets[:, [i, j]]
            jac = np.empty((len(r), 2, 2))
            for k in range(2):
                step = np.zeros(2)
                step[k] = h
                jac[:, :, k] = (self._nets(r, turn, offset + step)[:, [i, j]] - miss) / h
            offset = offset - np.linalg.solve(jac, miss[..., None])[..., 0]
        return offset, self._nets(r, turn, offset)

    def peak_command(self, r: float) -> float:
        """The largest prop command over a cycle of size r, the props' lag compensated."""
        t = np.arange(CYCLE_STEPS) * self.period_s / CYCLE_STEPS
        u, du = self._controls(t, r, 1.0, (0.0, 0.0))
        cal = self.calibration
        speeds = np.array([cal.speeds_from_twist(x) for x in u + self.lag_s * du])
        return float(np.abs(speeds).max())

    def rate_at(self, r: float) -> float:
        """The exact rate along the axis of a cycle of size r, run the way that moves it
        forward, without closing offsets (they change it by well under 1 %): one cycle's
        flow, integrated."""
        nets = [self._nets(np.array([r]), turn, np.zeros((1, 2)))[0] for turn in (1.0, -1.0)]
        return max(abs(float(n[AXES.index(self.axis)])) for n in nets) / self.period_s

    @cached_property
    def r_max(self) -> float:
        """The largest loop whose commands fit in COMMAND_SHARE of 8 bits (they grow with r)."""
        probe = 0.1
        return probe * COMMAND_SHARE * COMMAND_MAX / self.peak_command(probe)

    @cached_property
    def _tables(self) -> dict[float, tuple[Array, Array, Array]]:
        """For each way round: loop sizes, their closing offsets, and their motion per
        second of cycle."""
        sizes = np.linspace(0.0, self.r_max, TABLE_POINTS)
        out = {}
        for turn in (1.0, -1.0):
            offset, nets = self._closed(sizes[1:], turn)
            out[turn] = (
                sizes,
                np.vstack([np.zeros(2), offset]),
                np.vstack([np.zeros(6), nets]) / self.period_s,
            )
        return out

    @cached_property
    def turn_forward(self) -> float:
        """Which way round moves the vehicle forward along the axis."""
        _, _, rates = self._tables[1.0]
        return math.copysign(1.0, float(rates[-1, AXES.index(self.axis)]))

    @property
    def top(self) -> float:
        """The fastest the assist flies this axis (rad/s or m/s): the largest loop's rate,
        the slower of the two ways round."""
        i = AXES.index(self.axis)
        return float(min(abs(self._tables[t][2][-1, i]) for t in (1.0, -1.0)))

    def loop_for(self, rate: float) -> Loop:
        """The cycle that flies `rate` along the axis (at most the top, either way)."""
        turn = self.turn_forward if rate >= 0 else -self.turn_forward
        sizes, offsets, rates = self._tables[turn]
        i = AXES.index(self.axis)
        along = np.abs(rates[:, i])
        r = float(np.interp(min(abs(rate), self.top), along, sizes))
        off = (float(np.interp(r, sizes, offsets[:, 0])), float(np.interp(r, sizes, offsets[:, 1])))
        return Loop(r, turn, off, float(np.interp(r, sizes, rates[:, i])))


def bracket_cycles(
    prop_ok: int, calibration: Calibration, period_s: float, lag_s: float
) -> dict[str, BracketCycle]:
    """For each axis the healthy props do not push directly, the single bracket of two
    they do that reaches it (the one of two rotations first, where there are several); an
    axis no single bracket reaches is left out."""
    return {
        axis: BracketCycle(axis, a, b, period_s, lag_s, calibration)
        for axis, (a, b) in single_brackets(direct_axes(prop_ok)).items()
    }


def single_brackets(direct: Sequence[str]) -> dict[str, tuple[str, str]]:
    """For each axis not in `direct`, the single bracket [a, b] of two direct axes that
    reaches it (the one of two rotations first, where there are several); an axis no single
    bracket reaches is left out."""
    out: dict[str, tuple[str, str]] = {}
    for axis in AXES:
        if axis in direct:
            continue
        target = _basis(axis)
        found: list[tuple[int, str, str, float]] = []
        for a in direct:
            for b in direct:
                if AXES.index(a) >= AXES.index(b):
                    continue
                along = float(se3.bracket(_basis(a), _basis(b)) @ target)
                if abs(along) > 0.5:
                    rotations = (a in ROTATION_AXES) + (b in ROTATION_AXES)
                    found.append((-rotations, a, b, along))
        if found:
            _, a, b, _sign = min(found)
            out[axis] = (a, b)
    return out
