"""The feasibility verdict: can the props left hold the vehicle against what pushes it (the
water current, a prop stuck spinning)? Physics only: the props' geometry, calibration and
8 bits, the Lie algebra they generate, and the push; never how any flight went.

For each body axis the props left reach a top speed: directly, 8 bits of a whole pair to
that axis alone; through a bracket of two axes they push, the fastest bracket cycle
(`bracket_cycles`) whose borrowed rotation axes swing no more than MAX_SWING_RAD, over
cycles of up to MAX_PERIOD_S. A run is infeasible when the props left are not controllable
on SE(3), or when what pushes the vehicle along some axis (the current seen in the body
frame at the attitude it must hold, less twice its standard error, plus a stuck prop's
push) is more than the props left reach along it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from protocol.vehicle import COMMAND_MAX, Calibration
from scamp_cli.json_documents import JsonObject

from .authority import Authority, controllability
from .axes import AXES, ROTATION_AXES
from .bracket_cycles import BracketCycle, bracket_cycles, direct_axes, pair_axes
from .se3 import Array

MAX_SWING_RAD = math.radians(30.0)  # a borrowed rotation axis swings no further
MAX_PERIOD_S = 12.0  # the longest bracket cycle
PERIODS_S = (2.0, 4.0, 6.0, 8.0, 10.0, 12.0)
SIGMAS = 2.0  # how far below its estimate the current may be, in standard errors
NEGLIGIBLE_SIGMA = 5e-5  # m/s (or rad/s): an uncertainty not worth saying


@dataclass(frozen=True)
class Reach:
    """How the props left move the vehicle along one axis, and how fast at most."""

    axis: str
    how: str  # "direct", "brackets of A and B", or "never"
    top: float  # rad/s or m/s

    def words(self) -> str:
        if self.how == "never":
            return f"{self.axis}: never"
        return f"{self.axis} {_amount(self.axis, self.top)} ({self.how})"


@dataclass(frozen=True)
class Verdict:
    feasible: bool
    reason: str | None  # one line in numbers, when infeasible
    controllable: bool
    reaches: tuple[Reach, ...]
    push: tuple[float, ...]  # what pushes the vehicle, a body twist (rad/s, m/s)
    push_sigma: tuple[float, ...]

    def summary(self) -> JsonObject:
        return {
            "verdict": "feasible" if self.feasible else "infeasible",
            "reason": self.reason,
            "controllable": self.controllable,
            "reach": {r.axis: {"how": r.how, "top": round(r.top, 6)} for r in self.reaches},
            "push": {a: round(v, 6) for a, v in zip(AXES, self.push, strict=True)},
            "push_sigma": {a: round(v, 6) for a, v in zip(AXES, self.push_sigma, strict=True)},
        }


def _amount(axis: str, value: float) -> str:
    if axis in ROTATION_AXES:
        return f"{math.degrees(value):.2f} deg/s"
    return f"{1000 * value:.1f} mm/s"


def fastest_bracket(cycle: BracketCycle) -> float:
    """The fastest this bracket flies its axis: over cycle lengths up to MAX_PERIOD_S, the
    largest loop 8 bits carry, made smaller where its borrowed rotation axes would swing
    further than MAX_SWING_RAD (a cardioid of size r swings its first axis by 2r, its second
    by 1.3r)."""
    best = 0.0
    for period in PERIODS_S:
        c = BracketCycle(
            cycle.axis, cycle.first, cycle.second, period, cycle.lag_s, cycle.calibration
        )
        best = max(best, c.rate_at(swing_capped(c)))
    return best


def swing_capped(cycle: BracketCycle) -> float:
    """The largest loop of the cycle that 8 bits carry and that swings neither borrowed
    rotation axis further than MAX_SWING_RAD."""
    r = cycle.r_max
    if cycle.first in ROTATION_AXES:
        r = min(r, MAX_SWING_RAD / 2.0)
    if cycle.second in ROTATION_AXES:
        r = min(r, MAX_SWING_RAD / 1.3)
    return r


@lru_cache(maxsize=64)
def reaches(prop_ok: int, calibration: Calibration, lag_s: float) -> tuple[Reach, ...]:
    """Each axis's reach with the props of `prop_ok` (STATUS's bits) healthy."""
    direct = direct_axes(prop_ok)
    cycles = bracket_cycles(prop_ok, calibration, MAX_PERIOD_S, lag_s)
    out = []
    for axis in AXES:
        if axis in direct:
            units = (
                calibration.rot_units_per_rad_s
                if axis in ROTATION_AXES
                else calibration.trans_units_per_m_s
            )
            out.append(Reach(axis, "direct", COMMAND_MAX / units))
        elif axis in cycles:
            c = cycles[axis]
            out.append(Reach(axis, f"brackets of {c.first} and {c.second}", fastest_bracket(c)))
        else:
            out.append(Reach(axis, "never", 0.0))
    return tuple(_with_lone_props(out, prop_ok, calibration))


def _with_lone_props(out: list[Reach], prop_ok: int, calibration: Calibration) -> list[Reach]:
    """A lone healthy prop of a broken pair pushes its pair's rotation and translation at
    once (speed u: u / (2 rot_units) rad/s and u / (2 trans_units) m/s). With the other of
    the two cancelled by its bracket, it reaches further along one of them: where that is
    faster than the axis's own bracket, it is the axis's reach."""
    by_axis = {r.axis: r for r in out}
    rot_units, trans_units = calibration.rot_units_per_rad_s, calibration.trans_units_per_m_s
    for pair in range(3):
        a, b = 2 * pair + 1, 2 * pair + 2
        alone = [n for n in (a, b) if prop_ok >> (n - 1) & 1]
        if len(alone) != 1:
            continue
        rot_axis, trans_axis = pair_axes(pair)
        rot, trans = by_axis[rot_axis], by_axis[trans_axis]
        rot_top = min(trans.top * trans_units / rot_units, COMMAND_MAX / (2 * rot_units))
        trans_top = min(rot.top * rot_units / trans_units, COMMAND_MAX / (2 * trans_units))
        lone = f"prop {alone[0]} alone, its"
        if rot_top > rot.top:
            by_axis[rot_axis] = Reach(
                rot_axis, f"{lone} {trans_axis} cancelled by brackets", rot_top
            )
        if trans_top > trans.top:
            by_axis[trans_axis] = Reach(
                trans_axis, f"{lone} {rot_axis} cancelled by brackets", trans_top
            )
    return [by_axis[a] for a in AXES]


def verdict(
    prop_ok: int,
    calibration: Calibration,
    lag_s: float,
    current_world: Array | None = None,
    current_sigma: Array | None = None,
    attitude: Array | None = None,
    known_push: Array | None = None,
    what: str = "",
) -> Verdict:
    """The verdict for the props of `prop_ok`: `current_world` (m/s, world frame) and its
    standard error, seen from the `attitude` the vehicle must hold (3x3, body to world);
    `known_push` a body twist that pushes the vehicle besides (a stuck prop). `what` names
    the change the verdict is for ("after prop 5, 6 failed")."""
    healthy = [n for n in range(1, 7) if prop_ok >> (n - 1) & 1]
    c = controllability(Authority.from_healthy_props(healthy, calibration))
    reach = reaches(prop_ok, calibration, lag_s)
    r = np.eye(3) if attitude is None else np.asarray(attitude, dtype=float)
    push = np.zeros(6)
    sigma = np.zeros(6)
    if current_world is not None:
        push[3:] = r.T @ np.asarray(current_world, dtype=float)
    if current_sigma is not None:
        sigma[3:] = np.sqrt((r.T**2) @ np.asarray(current_sigma, dtype=float) ** 2)
    if known_push is not None:
        push = push + np.asarray(known_push, dtype=float)
    lead = f"{what}: " if what else ""
    if not c.controllable:
        reason = (
            f"{lead}the props left are not controllable on SE(3): their Lie algebra has rank "
            f"{c.rank} and never reaches {', '.join(AXES[int(n[1]) - 1] for n in c.unreachable)}"
        )
        return Verdict(False, reason, False, reach, tuple(push), tuple(sigma))
    for k, rch in enumerate(reach):
        low = abs(push[k]) - SIGMAS * sigma[k]
        if low > rch.top:
            water = k >= 3 and current_world is not None
            pushed = known_push is not None and abs(float(known_push[k])) > 0
            source = (
                "the current's and the push's" if water and pushed
                else "the current's" if water else "the push's"
            )  # fmt: skip
            reason = (
                f"{lead}{source} {rch.axis} {_amount(rch.axis, abs(push[k]))}"
                + (f" (+- {_amount(rch.axis, sigma[k])})" if sigma[k] > NEGLIGIBLE_SIGMA else "")
                + f" is above the {_amount(rch.axis, rch.top)} the props left reach in "
                f"{rch.axis} ({rch.how})"
            )
            return Verdict(False, reason, True, reach, tuple(push), tuple(sigma))
    return Verdict(True, None, True, reach, tuple(push), tuple(sigma))
