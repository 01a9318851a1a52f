"""A leg that needs a direction the authority pushes only through a bracket, flown as that
bracket's cycles (bracket_cycles.py) instead of the paper's slow sinusoids.

The paper's scripts and the general planner reach a lost direction with small sinusoids
whose bracket grows as eps^2; fitted to 8 bits after a yaw pair's loss, 33 mm of sway takes
script (10) 85 s and the general planner 18 s. One cardioid of roll and heave carries 8
bits' worth of their bracket: the fastest the feasibility verdict counts on, 17.5 mm/s of
sway. This script is n such cycles, one for each lost direction the target asks for, each
sized for its share of the target over the leg, with a half-sine on every control for what
it pushes directly; Newton on the exact flow (refine.py) then meets the target exactly.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from protocol.vehicle import Calibration

from .authority import Authority, controllability
from .axes import AXES
from .bracket_cycles import BracketCycle, single_brackets
from .errors import PlanningError
from .feasibility import MAX_PERIOD_S, swing_capped
from .refine import direct_terms
from .script import MotionScript, Term
from .se3 import Array

#: the share of a cycle's reach (the verdict's) a leg asks of it at most: all of it (at 0.6
#: and 0.9 park-yaw-failure in 13 to 15 mm/s of sway could not carry the drift); a cycle
#: takes 95 % of 8 bits at its reach, and a script the direct terms push past 8 bits is
#: stretched to fit (commands.stretch_to_fit)
RATE_SHARE = 1.0
MIN_PERIOD_S = 4.0  # the shortest cycle (the longest: the verdict's MAX_PERIOD_S)
#: a lost direction asked for less than this (rad or m) is left to Newton's corrections
NEGLIGIBLE = 1e-4


def basis_axes(authority: Authority) -> list[str]:
    """The axes the authority pushes as controls of their own (A1..A6 rows)."""
    out = []
    for row in authority.directions:
        nonzero = np.flatnonzero(np.abs(row) > 1e-12)
        if len(nonzero) == 1 and abs(row[nonzero[0]] - 1.0) < 1e-12:
            out.append(AXES[int(nonzero[0])])
    return out


def lost_axes(authority: Authority, gamma: Array | None = None) -> list[str]:
    """The axes no control of the authority pushes directly, the rank condition's depth 0
    (those the target `gamma` asks for beyond NEGLIGIBLE, if given)."""
    depth = controllability(authority).direction_depth
    return [
        axis
        for k, axis in enumerate(AXES)
        if depth[f"A{k + 1}"] != 0 and (gamma is None or abs(gamma[k]) > NEGLIGIBLE)
    ]


def cycles_fly(authority: Authority) -> bool:
    """The authority lacks some axis, and reaches each it lacks by a single bracket of two
    axes it pushes: any leg for it can be flown as cycles."""
    brackets = single_brackets(basis_axes(authority))
    lost = lost_axes(authority)
    return bool(lost) and all(axis in brackets for axis in lost)


def cycle_script(
    authority: Authority,
    gamma_f: Array,
    t_f: float,
    calibration: Calibration,
    lag_s: float,
) -> MotionScript:
    """The cycles for `gamma_f` over about `t_f` seconds (longer where the lost directions
    ask more than RATE_SHARE of their cycles' reach), unrefined."""
    g = np.asarray(gamma_f, dtype=float)
    brackets = single_brackets(basis_axes(authority))
    lost = lost_axes(authority, g)  # a target that asks for none: the direct terms alone
    missing = [a for a in lost if a not in brackets]
    if missing:
        raise PlanningError(
            f"cycles: {authority} reaches {', '.join(missing)} by no single bracket of two "
            "axes it pushes"
        )
    # a longer cycle is a faster one (its loop grows with the period, until the swing
    # binds): the longest that divides the leg, lengthened, then repeated, until it is fast
    # enough for what the target asks
    n = max(1, math.ceil(t_f / MAX_PERIOD_S))
    period = min(MAX_PERIOD_S, max(MIN_PERIOD_S, t_f / n))
    while True:
        cycles = {a: _cycle(a, *brackets[a], period, lag_s, calibration) for a in lost}
        slow = [
            a
            for a, c in cycles.items()
            if abs(g[AXES.index(a)]) / (n * period) > RATE_SHARE * _reach(c)
        ]
        if not slow:
            break
        if period < MAX_PERIOD_S:
            period = min(MAX_PERIOD_S, 1.25 * period)
        else:
            n += 1
    total = n * period
    omega = 2 * math.pi / period
    index = {name: j for j, name in enumerate(authority.names)}
    terms: list[Term] = []
    amps: dict[str, float] = {}
    for axis, cycle in cycles.items():
        loop = cycle.loop_for(g[AXES.index(axis)] / total)
        first, second = (
            _control(authority, index, cycle.first),
            _control(authority, index, cycle.second),
        )
        a, b = f"cyc_{axis}_a", f"cyc_{axis}_b"
        # u_first = r w (sin 2th - sin th) + off, u_second = turn r w (cos th - cos 2th) + off
        terms += [
            Term(first, 0.0, total, "sin", 2, 0.0, a, omega),
            Term(first, 0.0, total, "sin", 1, 0.0, a, -omega),
            Term(second, 0.0, total, "cos", 1, 0.0, b, omega),
            Term(second, 0.0, total, "cos", 2, 0.0, b, -omega),
            Term(first, 0.0, total, "cos", 0, 0.0, f"off_{axis}_a"),
            Term(second, 0.0, total, "cos", 0, 0.0, f"off_{axis}_b"),
        ]
        amps |= {
            a: loop.r,
            b: loop.turn * loop.r,
            f"off_{axis}_a": loop.offset[0],
            f"off_{axis}_b": loop.offset[1],
        }
    direct, starts = direct_terms(authority, g, total, omega)
    return MotionScript(
        name="cycles",
        directions=authority.directions,
        direction_names=authority.names,
        terms=(*terms, *direct),
        amplitudes=amps | starts,
        t_f=total,
        omega=omega,
        params={"T": period, "omega": omega, "M": n},
        gamma_f=tuple(float(v) for v in g),
    )


@lru_cache(maxsize=256)
def _cycle(
    axis: str, first: str, second: str, period: float, lag_s: float, calibration: Calibration
) -> BracketCycle:
    """One cycle, kept: its tables of loop sizes (about a second to build) serve every plan
    of the same period in this process (a leg's lag compensation plans it three times)."""
    return BracketCycle(axis, first, second, period, lag_s, calibration)


@lru_cache(maxsize=256)
def _reach(cycle: BracketCycle) -> float:
    """The fastest the cycle flies its axis, its swing capped (the verdict's reach)."""
    return cycle.rate_at(swing_capped(cycle))


def _control(authority: Authority, index: dict[str, int], axis: str) -> int:
    return index[f"A{AXES.index(axis) + 1}"]
