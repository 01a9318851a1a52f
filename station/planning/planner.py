"""One entry point for every script by name: build, refine, stretch, check, and report."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from . import se3
from .authority import Authority, Controllability, controllability, require_controllable
from .commands import CommandRange, command_range, quantization_error, require_fits, stretch_to_fit
from .errors import PlanningError
from .flow import exact_flow
from .paper_scripts import AUTHORITY_A, AUTHORITY_B, PAPER_SCRIPTS
from .refine import refine, synthesize
from .script import MotionScript

SCRIPT_NAMES = (*PAPER_SCRIPTS, "general")

#: the paper's own numbers, the default of each script
PAPER_DEFAULTS: dict[str, dict[str, object]] = {
    "a": {"gamma": (0.02, -0.02, 0.03, 0.05, 0.04, -0.03), "eps": 0.1, "t_f": 20.0, "M": 4},
    "b": {"gamma": (0.02, -0.02, 0.03, 0.05, 0.01, -0.03), "eps": 0.14, "t_f": 32.0, "M": 3},
    "yaw": {"gamma": (0, 0, 0.2, 0, 0, 0), "eps": 0.1, "t_f": 22.0, "M": 10},
    "experiment": {"gamma": (0, 0, math.pi, 0, 0, 0), "eps": 0.4, "t_f": 58.0, "M": 6.25},
    "park-a": {"gamma": (0, 0, 0, 0, 0.05, 0), "eps": 0.05, "t_f": 16.0, "M": 7},
    "park-b": {"gamma": (0, 0, 0, 0, 0.05, 0), "eps": 0.14, "t_f": 16.0, "M": 3},
    "general": {"gamma": (0, 0, 0, 0, 0.05, 0), "eps": 0.1, "t_f": 16.0, "M": None},
}

SCRIPT_AUTHORITY = {
    "a": ",".join(AUTHORITY_A),
    "park-a": ",".join(AUTHORITY_A),
    "b": ",".join(AUTHORITY_B),
    "park-b": ",".join(AUTHORITY_B),
    "yaw": "A1,A2",
    "experiment": "A1,A2",
}


def leg_target(gamma_f: np.ndarray, legs: int) -> np.ndarray:
    """Intermediate target points (Section 5): the geodesic exp(s log X_f) cut into `legs`
    equal legs. By left invariance every leg X_{k-1}^-1 X_k = exp(log(X_f)/legs) is the same
    small maneuver, so one script serves them all, started from wherever the vehicle is."""
    if legs < 1:
        raise PlanningError(f"legs must be 1 or more, got {legs}")
    return se3.gamma(se3.exp(se3.log(se3.from_gamma(gamma_f)) / legs))


@dataclass(frozen=True)
class Plan:
    script: MotionScript
    authority: Authority
    controllability: Controllability
    gamma_final: np.ndarray
    error: float
    commands: CommandRange
    newton_steps: int | None = None
    notes: list[str] = field(default_factory=list)
    legs: int = 1
    gamma_total: tuple[float, ...] | None = None  # the whole maneuver, when in legs

    def quantization_error(self, rate_hz: float) -> float:
        return quantization_error(self.script, self.authority, rate_hz)


def plan(
    name: str,
    gamma_f: tuple[float, ...] | None = None,
    t_f: float | None = None,
    eps: float | None = None,
    m: float | None = None,
    authority: str | Authority | None = None,
    refined: bool = False,
    stretch: bool = False,
    ignore_limits: bool = False,
    legs: int = 1,
) -> Plan:
    if name not in SCRIPT_NAMES:
        raise PlanningError(f"unknown script {name!r}; choose one of {', '.join(SCRIPT_NAMES)}")
    d = PAPER_DEFAULTS[name]
    g = np.asarray(gamma_f if gamma_f is not None else d["gamma"], dtype=float)
    tf = float(t_f if t_f is not None else cast(float, d["t_f"]))
    e = float(eps if eps is not None else cast(float, d["eps"]))
    mm = m if m is not None else cast(float | None, d["M"])
    g_total = g
    if legs != 1:
        g = leg_target(g_total, legs)
        tf = tf / legs
    if name == "general":
        auth = authority if isinstance(authority, Authority) else Authority.parse(authority or "b")
    else:
        if authority is not None:
            raise PlanningError(
                f"{name}: the paper's script has its own authority "
                f"({SCRIPT_AUTHORITY[name]}); --authority goes with 'general'"
            )
        auth = Authority.parse(SCRIPT_AUTHORITY[name])
    # yaw and experiment push roll and pitch only: not controllable in all of se(3), but
    # their target needs only the bracket of the two (reported as such, not refused)
    ctrl = require_controllable(auth, g) if name in ("general", "a", "b") else controllability(auth)
    notes: list[str] = []
    steps = None
    if name == "general":
        periods = int(mm) if mm else None
        if periods is not None and periods < 1.0 / (math.pi * e):
            raise PlanningError(
                f"general: M = {periods} is below 1/(pi eps) = {1 / (math.pi * e):.3f}"
            )
        r = synthesize(auth, g, tf, e, periods)
        script, steps = r.script, r.steps
    else:
        script = PAPER_SCRIPTS[name](g, tf, e, float(mm))  # type: ignore[arg-type]
        notes += list(script.notes)
        if refined:
            r = refine(script)
            script, steps = r.script, r.steps
    if stretch:
        before = script.t_f
        script = stretch_to_fit(script, auth)
        if script.t_f != before:
            notes.append(f"stretched t_f from {before:g} s to {script.t_f:.3f} s to fit 8 bits")
    cmd = command_range(script, auth) if ignore_limits else require_fits(script, auth)
    if not cmd.fits:
        notes.append(
            f"saturates: prop {cmd.prop} needs {cmd.peak:.0f} at t = {cmd.time:.2f} s "
            f"(stretch t_f x {cmd.stretch_needed:.3f} to fit)"
        )
    x_leg = exact_flow(script)
    if legs == 1:
        gamma_final = se3.gamma(x_leg)
        return Plan(
            script,
            auth,
            ctrl,
            gamma_final,
            float(np.linalg.norm(gamma_final - g)),
            cmd,
            steps,
            notes,
        )
    gamma_final = se3.gamma(np.linalg.matrix_power(x_leg, legs))
    err = float(np.linalg.norm(gamma_final - g_total))
    notes.append(
        f"{legs} legs of {script.t_f:.4g} s, each to gamma "
        f"({', '.join(f'{v:.4g}' for v in g)}); end point and error are of the whole maneuver"
    )
    return Plan(script, auth, ctrl, gamma_final, err, cmd, steps, notes, legs, tuple(g_total))
