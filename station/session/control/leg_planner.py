"""Planning one leg for the vehicle, as a plain function a worker process can run (the
event loop keeps streaming and reading meanwhile; planning holds the CPU for a while)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from protocol.vehicle import Calibration

from ...planning import se3
from ...planning.actuators import PropModel, VehiclePlan, fit_and_predict, predicted_miss
from ...planning.authority import Authority
from ...planning.authority import rotations_only as authority_rotations_only
from ...planning.commands import stretch_to_fit
from ...planning.cycle_script import cycle_script
from ...planning.errors import PlanningError
from ...planning.planner import SCRIPT_AUTHORITY, plan
from ...planning.refine import TOLERANCE, Stalled, refine
from ...planning.script import MotionScript

#: the paper's scripts by the authority they are written for
PAPER_SCRIPT_FOR = {("A1", "A2", "A3", "A4"): "a", ("A1", "A2", "A4"): "b"}
PAPER_EPS = {"a": 0.1, "b": 0.14}


def preferred_script(authority: Authority) -> str:
    """The paper's own script where the authority is one of its examples, else general."""
    return PAPER_SCRIPT_FOR.get(tuple(authority.names), "general")


class LegError(PlanningError):
    """Why a leg could not be planned (one sentence)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LegRequest:
    """Everything a worker process needs to plan one leg. `candidates`: (duration, relative
    target) pairs to try; the shortest predicted to land within `good_enough` (radians and
    metres of se(3)) is taken, else the closest."""

    candidates: tuple[tuple[float, tuple[float, ...]], ...]
    script: str
    authority: Authority
    props: PropModel
    rate_hz: float
    calibration: Calibration
    compensate: bool
    eps: float | None = None
    periods: float | None = None  # M, the script's periods
    refined: bool = False
    good_enough: float = 0.0

    def __post_init__(self) -> None:
        if not self.candidates:
            raise ValueError("a leg request needs at least one (duration, target) candidate")


def best_leg(request: LegRequest) -> VehiclePlan:
    """plan_leg for each candidate: the shortest plan predicted to land within good_enough,
    else the one predicted to land closest (small corrections are at the mercy of the 8-bit
    rounding, which differs from plan to plan)."""
    plans: list[VehiclePlan] = []
    last: Exception | None = None
    for index, (tf, gamma) in enumerate(request.candidates):
        try:
            plan = plan_leg(request, tf, np.asarray(gamma, dtype=float))
            plans.append(replace(plan, candidate=index))
        except (LegError, ValueError, Stalled) as err:  # the other durations may do
            last = err
    if not plans:
        assert last is not None
        raise last
    good = [vp for vp in plans if vp.predicted_error <= request.good_enough]
    if good:
        return min(good, key=lambda vp: vp.script.t_f)
    return min(plans, key=lambda vp: vp.predicted_error)


#: of a leg's good_enough, the terminal error a stalled Newton may stop at and still fly:
#: the 8-bit forecast then says how close the leg lands. Within good_enough a stall is as
#: good as convergence for what the leg needs (a correction to 0.5 mm stalled at 5.5e-5,
#: a ninth of its tolerance, and ended level2-robustness's run 77 under a share of 0.25)
STALL_SHARE = 1.0


def refined_enough(
    script: MotionScript, good_enough: float, tol: float = TOLERANCE
) -> MotionScript:
    """The script refined on the exact flow (to `tol`); where Newton stalls at an error well
    within what the leg needs (a correction of half a millimetre stalled at 5e-5 and stopped
    the session: level2-robustness's run 73), where it stopped."""
    try:
        return refine(script, tol).script
    except Stalled as err:
        if err.refined.error <= STALL_SHARE * good_enough:
            return err.refined.script
        raise


def plan_leg(request: LegRequest, tf: float, gamma: np.ndarray) -> VehiclePlan:
    """One script of duration tf to the relative target gamma, fitted to 8 bits."""
    script, authority, refined = request.script, request.authority, request.refined
    eps, m = request.eps, request.periods
    props, rate_hz, calibration = request.props, request.rate_hz, request.calibration
    gamma = np.asarray(gamma, dtype=float)
    if script not in ("general", "cycles"):
        needed = SCRIPT_AUTHORITY[script].split(",")
        missing = [n for n in needed if n not in authority.names]
        if missing:
            raise LegError(
                f"script {script} needs {', '.join(missing)}, which the authority "
                f"{authority} does not have"
            )
        if script in PAPER_EPS:
            eps = eps or PAPER_EPS[script]
            m = m or max(3, int(np.ceil(1 / (np.pi * eps))))

    # an authority of rotations only keeps the vehicle where it is: a script refined for it
    # aims at the attitude alone (a prop model's pair asymmetry predicts a push it cannot
    # undo), and its miss is the attitude's
    rotations_only = authority_rotations_only(authority)

    push = props.push

    def _against_push(aim: np.ndarray, push: tuple[float, ...]) -> tuple[MotionScript, Authority]:
        """A known push (a stuck prop's) moves the vehicle through the flight and its
        settling: the script is sized for the aim less what the push carries (to first
        order), then refined with the push in its flow to land on the aim once the settling
        has carried it too, and again if it had to be stretched to fit the 8 bits."""
        drift = np.asarray(push, dtype=float)
        at_end = se3.from_gamma(aim) @ se3.exp(-props.settle_s * drift)
        goal = tuple(float(v) for v in se3.gamma(at_end))
        sized = np.asarray(goal) - tf * drift
        if script == "cycles":
            scr, auth = cycle_script(authority, sized, tf, calibration, props.lag_s), authority
        elif script == "general":
            pl = plan("general", tuple(sized), tf, eps, m, authority)
            scr, auth = pl.script, pl.authority
        else:  # the paper's script for the leg, refined to what the push leaves of it
            pl = plan(script, tuple(gamma), tf, eps, m, ignore_limits=True)
            scr, auth = pl.script, pl.authority
        scr = refined_enough(replace(scr, gamma_f=goal, drift=tuple(drift)), request.good_enough)
        fitted = stretch_to_fit(scr, auth)
        if fitted.t_f != scr.t_f:  # stretched: the push acts longer
            fitted = refined_enough(replace(fitted, name=scr.name), request.good_enough)
        return fitted, auth

    def make(aim: np.ndarray) -> tuple[MotionScript, Authority]:
        if rotations_only:
            aim = np.concatenate([aim[:3], np.zeros(3)])
        if push is not None and not rotations_only:  # a push of translation alone leaves
            return _against_push(aim, push)  # the attitude as the controls take it
        if script == "cycles":  # asked only of an authority cycles fly (LegAsk.request)
            cycles = cycle_script(authority, aim, tf, calibration, props.lag_s)
            scr = refined_enough(cycles, request.good_enough)
            return stretch_to_fit(scr, authority), authority
        if script == "general":
            pl = plan("general", tuple(aim), tf, eps, m, authority, stretch=True)
            return pl.script, pl.authority
        # the paper's script for the leg itself; another aim is reached by refining it
        pl = plan(script, tuple(gamma), tf, eps, m, ignore_limits=True)
        scr = pl.script
        if refined or not np.allclose(aim, gamma):
            scr = refine(replace(scr, gamma_f=tuple(float(v) for v in aim))).script
        return stretch_to_fit(scr, pl.authority), pl.authority

    if request.compensate:
        return fit_and_predict(
            make,
            gamma,
            props,
            rate_hz,
            calibration,
            True,
            iterations=3 if props.body is None else 6,
            attitude_only=rotations_only,
        )
    scr, a = make(gamma)
    cmds = props.commands(scr, a, rate_hz, calibration, compensate=False)
    pred = props.predicted_gamma(cmds, rate_hz, calibration, settle_s=props.settle_s)
    miss = predicted_miss(se3.from_gamma(gamma), pred, rotations_only)
    return VehiclePlan(scr, cmds, pred, miss, 1)
