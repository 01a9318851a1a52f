"""The motion scripts printed in the paper, each a function of (gamma_f, t_f, eps, M).

Misprints, as read against the paper's own numbers (see docs/planner.md):
- (11): eps*u2 = alpha2 sin(omega t) lacks the factor omega every other segment has;
  without it the yaw comes out pi times too small. We use alpha2 omega sin(omega t).
- (10): on [t6, t9], eps*u2 = alpha2 sin(omega (t - t6)) lacks omega likewise; we use
  alpha2 omega sin(omega (t - t6)), which is also what (11), derived from it, needs.
Sign rule used to check every amplitude formula: a pair of sinusoids a*omega*sin(omega t)
on X and b*omega*sin(omega (t - T/4)) on Y, over M periods, moves the vehicle by about
pi*a*b*M along [X, Y].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .errors import PlanningError, TooFarForOneScript
from .script import MotionScript, Term

AUTHORITY_A = ("A1", "A2", "A3", "A4")
AUTHORITY_B = ("A1", "A2", "A4")
SMALL = 10.0  # how many eps (or eps^2) a target may be for one script: beyond, use waypoints


def _basis(names: Sequence[str]) -> np.ndarray:
    return np.array([np.eye(6)[int(n[1]) - 1] for n in names])


def _check(
    name: str, gamma_f: Sequence[float], t_f: float, eps: float, m: float, integer_m: bool = True
) -> np.ndarray:
    g = np.asarray(gamma_f, dtype=float)
    if g.shape != (6,):
        raise PlanningError(f"{name}: gamma needs 6 numbers, got {len(g)}")
    if not eps > 0:
        raise PlanningError(f"{name}: eps must be positive, got {eps}")
    if not t_f > 0:
        raise PlanningError(f"{name}: t_f must be positive, got {t_f}")
    if m < 1.0 / (math.pi * eps) - 1e-9:
        raise PlanningError(
            f"{name}: M = {m:g} is below 1/(pi eps) = {1 / (math.pi * eps):.3f}; choose M >= "
            f"{math.ceil(1 / (math.pi * eps))}"
        )
    if integer_m and m != int(m):
        raise PlanningError(f"{name}: M must be a whole number of periods, got {m:g}")
    return g


def _too_far(name: str, g: np.ndarray, limits: dict[int, float]) -> None:
    for i, limit in limits.items():
        if abs(g[i]) > limit:
            raise TooFarForOneScript(
                f"{name}: gamma_f{i + 1} = {g[i]:g} is too far from the identity for one "
                f"script (at most {limit:.4g} here); plan through intermediate target points "
                "(--legs)"
            )


NOT_MOVED = 1e-12  # a coordinate this small is 0: what a round trip through a pose leaves


def _only(name: str, g: np.ndarray, allowed: set[int]) -> None:
    other = [i + 1 for i in range(6) if i not in allowed and abs(g[i]) > NOT_MOVED]
    if other:
        raise PlanningError(
            f"{name}: moves only gamma_{', gamma_'.join(str(i + 1) for i in sorted(allowed))}; "
            f"gamma_{', gamma_'.join(map(str, other))} must be 0 (use the full script)"
        )


def _root4(x: float) -> float:
    return float(x**0.25)


def _cbrt(x: float) -> float:
    return math.copysign(abs(x) ** (1.0 / 3.0), x)


def _ratio(num: float, den: float) -> float:
    return num / den if den else 0.0


def script_a(gamma_f: Sequence[float], t_f: float, eps: float, m: float) -> MotionScript:
    """Equation (9): authority {A1, A2, A3, A4}, O(eps^2) accurate for gamma_f = O(eps)."""
    g = _check("a", gamma_f, t_f, eps, m)
    _too_far("a", g, dict.fromkeys(range(6), SMALL * eps))
    return _script_a("a", g, t_f, eps, m, t_f / (m + 1.5), with_direct=True)


def park_a(gamma_f: Sequence[float], t_f: float, eps: float, m: float) -> MotionScript:
    """The parking maneuver with Example (a) authority: (9) on [0, t3] only, T = t_f/(M+1)."""
    g = _check("park-a", gamma_f, t_f, eps, m)
    _only("park-a", g, {4, 5})
    _too_far("park-a", g, {4: SMALL * eps, 5: SMALL * eps})
    return _script_a("park-a", g, t_f, eps, m, t_f / (m + 1), with_direct=False)


def _script_a(
    name: str, g: np.ndarray, t_f: float, eps: float, m: float, period: float, with_direct: bool
) -> MotionScript:
    w = 2 * math.pi / period
    t1 = period / 4
    t2 = t1 + m * period
    t3 = t2 + 3 * period / 4
    t4 = t3 + period / 2
    a4 = _root4((g[4] ** 2 + g[5] ** 2) / (math.pi**2 * m**2))
    a2 = _ratio(g[5], a4 * math.pi * m)
    a3 = -_ratio(g[4], a4 * math.pi * m)
    terms = [
        Term(1, t1, t2, "sin", 1, t1, "alpha2", w),
        Term(2, t1, t2, "sin", 1, t1, "alpha3", w),
        Term(3, 0.0, t3, "sin", 1, 0.0, "alpha4", w),
    ]
    amps = {"alpha2": a2, "alpha3": a3, "alpha4": a4}
    if with_direct:
        for j in range(4):
            terms.append(Term(j, t3, t4, "sin", 1, t3, f"direct{j + 1}", w))
            amps[f"direct{j + 1}"] = 0.5 * g[j]
    return MotionScript(
        name=name,
        directions=_basis(AUTHORITY_A),
        direction_names=AUTHORITY_A,
        terms=tuple(terms),
        amplitudes=amps,
        t_f=t4 if with_direct else t3,
        omega=w,
        params={"T": period, "omega": w, "M": m, "eps": eps, "t1": t1, "t2": t2, "t3": t3}
        | ({"t4": t4} if with_direct else {}),
        gamma_f=tuple(g),
    )


def script_b(gamma_f: Sequence[float], t_f: float, eps: float, m: float) -> MotionScript:
    """Equation (10): authority {A1, A2, A4}; O(eps^3) accurate for gamma_f = O(eps^2)."""
    g = _check("b", gamma_f, t_f, eps, m)
    _too_far("b", g, {i: SMALL * eps for i in (0, 1, 2, 3, 5)} | {4: SMALL * eps**2})
    return _script_b("b", g, t_f, eps, m, t_f / (3 * (m + 1) + 0.5), with_tail=True)


def park_b(gamma_f: Sequence[float], t_f: float, eps: float, m: float) -> MotionScript:
    """The parking maneuver with Example (b) authority: (10) on [0, t6], T = t_f/(2(M+1))."""
    g = _check("park-b", gamma_f, t_f, eps, m)
    _only("park-b", g, {4})
    _too_far("park-b", g, {4: SMALL * eps**2})
    return _script_b("park-b", g, t_f, eps, m, t_f / (2 * (m + 1)), with_tail=False)


def _script_b(
    name: str, g: np.ndarray, t_f: float, eps: float, m: float, period: float, with_tail: bool
) -> MotionScript:
    w = 2 * math.pi / period
    q = period / 4
    t = [0.0, q]
    for step in (m * period, 3 * q, q, m * period, 3 * q, q, m * period, 3 * q, 2 * q):
        t.append(t[-1] + step)
    # t[k] is t_k of the paper (t[0] = 0)
    r2 = _cbrt(g[4] / (6 * math.pi * m))
    r1 = math.sqrt(abs(_ratio(g[4], r2 * math.pi * m)))
    r4 = _ratio(g[4], r1 * r2 * math.pi * m)
    a2 = _root4((g[2] ** 2 + g[5] ** 2) / (math.pi**2 * m**2))
    a1 = -_ratio(g[2], a2 * math.pi * m)
    a4 = -_ratio(g[5], a2 * math.pi * m)
    terms = [
        Term(0, 0.0, t[6], "sin", 1, 0.0, "rho1", w),
        Term(1, 0.0, t[1], "sin", 1, 0.0, "rho2", 2 * w),
        Term(1, t[1], t[2], "cos", 2, t[1], "rho2", 2 * w),
        Term(1, t[2], t[3], "cos", 1, t[2], "rho2", 2 * w),
        Term(1, t[3], t[4], "sin", 1, t[3], "rho2", -2 * w),
        Term(1, t[4], t[5], "cos", 2, t[4], "rho2", -2 * w),
        Term(1, t[5], t[6], "cos", 1, t[5], "rho2", -2 * w),
        Term(2, 0.0, t[3], "sin", 1, 0.0, "rho4", w),
    ]
    amps = {"rho1": r1, "rho2": r2, "rho4": r4}
    if with_tail:
        terms += [
            Term(0, t[7], t[8], "sin", 1, t[7], "alpha1", w),
            Term(1, t[6], t[9], "sin", 1, t[6], "alpha2", w),  # misprint: omega restored
            Term(2, t[7], t[8], "sin", 1, t[7], "alpha4", w),
        ]
        amps |= {"alpha1": a1, "alpha2": a2, "alpha4": a4}
        for j, axis in enumerate((0, 1, 3)):
            terms.append(Term(j, t[9], t[10], "sin", 1, t[9], f"direct{axis + 1}", w))
            amps[f"direct{axis + 1}"] = 0.5 * g[axis]
    end = t[10] if with_tail else t[6]
    params = {"T": period, "omega": w, "M": m, "eps": eps}
    params |= {f"t{k}": t[k] for k in range(1, 11 if with_tail else 7)}
    return MotionScript(
        name=name,
        directions=_basis(AUTHORITY_B),
        direction_names=AUTHORITY_B,
        terms=tuple(terms),
        amplitudes=amps,
        t_f=end,
        omega=w,
        params=params,
        gamma_f=tuple(g),
    )


def yaw(gamma_f: Sequence[float], t_f: float, eps: float, m: float) -> MotionScript:
    """Equation (11): pure yaw with roll and pitch only (u1 delayed a quarter period)."""
    g = _check("yaw", gamma_f, t_f, eps, m)
    _only("yaw", g, {2})
    _too_far("yaw", g, {2: SMALL * eps})
    period = t_f / (m + 1)
    w = 2 * math.pi / period
    s1 = period / 4
    s2 = s1 + m * period
    a2 = math.sqrt(abs(g[2]) / (math.pi * m))
    a1 = -a2 * float(np.sign(g[2]))
    return MotionScript(
        name="yaw",
        directions=_basis(("A1", "A2")),
        direction_names=("A1", "A2"),
        terms=(
            Term(0, s1, s2, "sin", 1, s1, "alpha1", w),
            Term(1, 0.0, t_f, "sin", 1, 0.0, "alpha2", w),  # misprint: omega restored
        ),
        amplitudes={"alpha1": a1, "alpha2": a2},
        t_f=t_f,
        omega=w,
        params={"T": period, "omega": w, "M": m, "eps": eps, "s1": s1, "s2": s2},
        gamma_f=tuple(g),
    )


def experiment(gamma_f: Sequence[float], t_f: float, eps: float, m: float) -> MotionScript:
    """Equation (12): the tank experiment, (11) with the roles of u1 and u2 exchanged.

    M need not be whole (the paper's run used 6.25): then roll and pitch do not return to
    zero at t_f, as the paper says, and the pendulum is left to right the vehicle.
    """
    g = _check("experiment", gamma_f, t_f, eps, m, integer_m=False)
    _only("experiment", g, {2})
    _too_far("experiment", g, {2: SMALL * eps})
    period = t_f / (m + 1)
    w = 2 * math.pi / period
    t1 = period / 4
    t2 = t1 + m * period
    a1 = math.sqrt(abs(g[2] / (math.pi * m)))
    a2 = _ratio(g[2], a1 * math.pi * m)
    notes = (
        ()
        if m == int(m)
        else (f"M = {m:g} is not whole: roll and pitch do not return to zero at t_f",)
    )
    return MotionScript(
        name="experiment",
        directions=_basis(("A1", "A2")),
        direction_names=("A1", "A2"),
        terms=(
            Term(0, 0.0, t_f, "sin", 1, 0.0, "alpha1", w),
            Term(1, t1, t2, "sin", 1, t1, "alpha2", w),
        ),
        amplitudes={"alpha1": a1, "alpha2": a2},
        t_f=t_f,
        omega=w,
        params={"T": period, "omega": w, "M": m, "eps": eps, "t1": t1, "t2": t2, "t3": t_f},
        gamma_f=tuple(g),
        notes=notes,
    )


PAPER_SCRIPTS = {
    "a": script_a,
    "b": script_b,
    "yaw": yaw,
    "experiment": experiment,
    "park-a": park_a,
    "park-b": park_b,
}
