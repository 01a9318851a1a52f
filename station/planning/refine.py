"""Synthesis beyond the paper: Newton iterations on a script's amplitudes against the exact flow.

The residual is the group error log(X_f^-1 X(t_f)), so it is zero exactly at the target;
each step is the minimum-norm Newton step (more amplitudes than the six residuals), with a
forward-difference Jacobian of the vectorised flow and a backtracking line search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from . import se3
from .authority import Authority, require_controllable
from .errors import PlanningError
from .flow import ScriptFlow
from .script import MotionScript, Term
from .se3 import Array

TOLERANCE = 1e-9
MAX_NEWTON = 15


@dataclass(frozen=True)
class Refined:
    script: MotionScript
    steps: int
    error: float  # |gamma(X(t_f)) - gamma_f|, Euclidean
    history: list[float] = field(default_factory=list)


class Stalled(PlanningError):
    """Newton stopped short of its tolerance; `refined` is where it stopped, for a caller
    to whom a small enough error will do."""

    def __init__(self, message: str, refined: Refined) -> None:
        super().__init__(message)
        self.refined = refined

    def __reduce__(self) -> tuple[type[Stalled], tuple[str, Refined]]:
        # raised in the planning worker, it is pickled back to the station: by default an
        # exception is rebuilt from its args alone, and this one's refined went missing, so
        # the station took the worker for dead ("the planning worker process died")
        return (Stalled, (str(self), self.refined))


def terminal_error(flow: ScriptFlow, amplitudes: Array, gamma_f: Array) -> float:
    return float(np.linalg.norm(flow.gamma_end(amplitudes) - gamma_f))


def newton(script: MotionScript, tol: float = TOLERANCE, max_steps: int = MAX_NEWTON) -> Refined:
    """Refine every amplitude of the script until X(t_f) meets its gamma_f within tol."""
    flow = ScriptFlow(script)
    gamma_f = np.array(script.gamma_f)
    x_f_inv = np.linalg.inv(se3.from_gamma(gamma_f))
    p = script.amplitude_vector().astype(float)

    def residual(q: Array) -> Array:
        return se3.log(x_f_inv @ flow.end(q))

    r = residual(p)
    history = [terminal_error(flow, p, gamma_f)]
    steps = 0
    while history[-1] >= tol and steps < max_steps:
        steps += 1
        dps = 1e-7 * np.maximum(1.0, np.abs(p))
        moved = np.tile(p, (len(p), 1))
        moved[np.arange(len(p)), np.arange(len(p))] += dps
        # every column's flow in one batched pass
        ends = flow.ends(moved)
        jac = np.empty((6, len(p)))
        for k in range(len(p)):
            jac[:, k] = (se3.log(x_f_inv @ ends[k]) - r) / dps[k]
        step = np.linalg.lstsq(jac, -r, rcond=None)[0]  # the minimum-norm Newton step
        norm = np.linalg.norm(r)
        for shrink in (1.0, 0.5, 0.25, 0.125, 0.0625):
            q = p + shrink * step
            rq = residual(q)
            if np.linalg.norm(rq) < norm:
                break
        else:
            break
        p, r = q, rq
        history.append(terminal_error(flow, p, gamma_f))
    refined = script.with_amplitudes(
        p, name=script.name if script.name.endswith("refined") else script.name + " (refined)"
    )
    if history[-1] >= tol:
        raise Stalled(
            f"{script.name}: Newton refinement stalled at terminal error {history[-1]:.3g} "
            f"after {steps} steps (the target may be too far for one script; use waypoints)",
            Refined(refined, steps, history[-1], history),
        )
    return Refined(refined, steps, history[-1], history)


def with_corrections(script: MotionScript) -> MotionScript:
    """The script plus zero-amplitude correction terms on every control: a half-sine over
    the whole maneuver (direct motion) and one period of sin and of cos at omega, so that
    Newton has amplitudes enough to cancel every component of the terminal error."""
    terms = list(script.terms)
    amps = dict(script.amplitudes)
    t_f = script.t_f
    half = math.pi / t_f
    for j, name in enumerate(script.direction_names):
        terms.append(Term(j, 0.0, t_f, "sin", half / script.omega, 0.0, f"fix_{name}", half))
        terms.append(Term(j, 0.0, t_f, "sin", 1, 0.0, f"fix_{name}_s", script.omega))
        terms.append(Term(j, 0.0, t_f, "cos", 1, 0.0, f"fix_{name}_c", script.omega))
        amps |= {f"fix_{name}": 0.0, f"fix_{name}_s": 0.0, f"fix_{name}_c": 0.0}
    return replace(script, terms=tuple(terms), amplitudes=amps)


def refine(script: MotionScript, tol: float = TOLERANCE) -> Refined:
    """`--refine`: any script, corrected by Newton until its terminal error is below tol."""
    return newton(with_corrections(script), tol)


def direct_terms(
    authority: Authority, gamma_f: Array, t_f: float, omega: float
) -> tuple[list[Term], dict[str, float]]:
    """A half-sine over [0, t_f] on every control (`d_NAME`), each starting at its share of
    the first-order projection of gamma_f onto the authority (a half-sine of this scale
    integrates to its amplitude)."""
    direct = np.linalg.lstsq(authority.directions.T, np.asarray(gamma_f, dtype=float), rcond=None)
    half = math.pi / t_f
    terms = [
        Term(j, 0.0, t_f, "sin", half / omega, 0.0, f"d_{name}", half / 2)
        for j, name in enumerate(authority.names)
    ]
    return terms, {f"d_{name}": float(direct[0][j]) for j, name in enumerate(authority.names)}


def harmonic_script(
    authority: Authority,
    gamma_f: Array,
    t_f: float,
    periods: int,
    harmonics: int,
    seed: int = 0,
    eps: float | None = None,
) -> MotionScript:
    """The averaging idea for any authority: on every control, sinusoids at omega, 2 omega,
    ... (1-1 resonances drive single brackets, 1-2 and 1-1-2 deeper ones) plus a half-sine
    for direct motion. Starting amplitudes: direct terms from the first-order projection of
    gamma_f, oscillating ones seeded at the size that the bracket depth calls for."""
    omega = 2 * math.pi * periods / t_f
    g = np.asarray(gamma_f, dtype=float)
    rng = np.random.default_rng(seed)
    depth = max(1, harmonics)
    # pi a b M per pair of amplitudes (depth 1) and so on: twice that size was found to make
    # Newton converge fastest over random targets for authorities (a), (b), (c) and failures
    size = 2.0 * (max(float(np.linalg.norm(g)), 1e-3) / (math.pi * periods)) ** (1.0 / (depth + 1))
    direct, amps = direct_terms(authority, g, t_f, omega)
    terms = []
    for j, name in enumerate(authority.names):
        terms.append(direct[j])  # each control's terms together, its half-sine first
        for k in range(1, harmonics + 1):
            for func in ("sin", "cos"):
                key = f"{func}{k}_{name}"
                terms.append(Term(j, 0.0, t_f, func, k, 0.0, key, omega))
                amps[key] = float(size * rng.normal())
    return MotionScript(
        name="general",
        directions=authority.directions,
        direction_names=authority.names,
        terms=tuple(terms),
        amplitudes=amps,
        t_f=t_f,
        omega=omega,
        params={"T": t_f / periods, "omega": omega, "M": periods, "harmonics": harmonics}
        | ({"eps": eps} if eps else {}),
        gamma_f=tuple(g),
    )


def synthesize(
    authority: Authority,
    gamma_f: Array,
    t_f: float,
    eps: float = 0.1,
    periods: int | None = None,
    tol: float = TOLERANCE,
    attempts: int = 4,
) -> Refined:
    """A refined script for any controllable authority, from the harmonic start above; for
    one of rotations only that reaches every attitude, to a target with no translation (the
    flow stays on SO(3), so Newton meets the three rotation residuals alone)."""
    c = require_controllable(authority, np.asarray(gamma_f))
    m = periods or max(2, math.ceil(1.0 / (math.pi * eps)))
    # a fully actuated authority needs no oscillation: the direct terms alone are exact
    harmonics = (c.depth if c.controllable else c.attitude_depth) or 0
    last: PlanningError | None = None
    total_steps = 0
    for seed in range(attempts):
        start = harmonic_script(authority, np.asarray(gamma_f), t_f, m, harmonics, seed, eps)
        try:
            done = newton(start, tol)
        except PlanningError as err:
            last = err
            total_steps += MAX_NEWTON
            continue
        return Refined(done.script, total_steps + done.steps, done.error, done.history)
    raise PlanningError(f"general: no script found for {authority}: {last}")
