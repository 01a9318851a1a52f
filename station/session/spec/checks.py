"""The pass/fail checks a session file may ask for, in one registry: each kind, what it
measures off the SessionResult and which limit it takes. The session file is validated
against this table, and judged by it."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from .result import CheckOutcome, SessionResult


@dataclass(frozen=True, slots=True)
class Check:
    """One check of a session file: a kind from CHECKS and its limit."""

    kind: str
    max: float | None = None
    expected: float | None = None
    tolerance: float | None = None
    name: str = ""


@dataclass(frozen=True, slots=True)
class CheckKind:
    limit: Literal["max", "expected"]  # `max = ...`, or `expected = ...` with a tolerance
    means: str
    observe: Callable[[SessionResult], float | None]
    degrees: bool = False  # an angle: -179.9 is 0.1 from 180


def _final(name: str) -> Callable[[SessionResult], float | None]:
    return lambda r: None if r.final is None else float(getattr(r.final, name))


def _yaw_vs_prediction(r: SessionResult) -> float | None:
    if r.final is None or not r.plans:
        return None
    return r.final.net_yaw_deg - math.degrees(r.plans[0].predicted_gamma[2])


def _switch_latency_ms(r: SessionResult) -> float | None:
    latencies = [
        1000 * (s.time_s - s.fault_time_s) for s in r.switches if s.fault_time_s is not None
    ]
    return max(latencies) if latencies else None


CHECKS: dict[str, CheckKind] = {
    "position_error_mm": CheckKind(
        "max", "final position error against the target", _final("position_error_mm")
    ),
    "attitude_error_deg": CheckKind(
        "max", "final attitude error against the target", _final("attitude_error_deg")
    ),
    "yaw_deg": CheckKind(
        "expected", "net yaw from start to end", _final("net_yaw_deg"), degrees=True
    ),
    "yaw_vs_prediction_deg": CheckKind(
        "expected", "measured net yaw less the first plan's forecast", _yaw_vs_prediction
    ),
    "switch_latency_ms": CheckKind(
        "max", "from an injected fault to its Level 2 switch, the longest", _switch_latency_ms
    ),
    "switches": CheckKind("expected", "Level 2 switches", lambda r: float(len(r.switches))),
    "watchdog_trips": CheckKind(
        "max", "watchdog trips, each re-armed", lambda r: float(len(r.watchdog_trips))
    ),
}


def judge(check: Check, result: SessionResult) -> CheckOutcome:
    kind = CHECKS[check.kind]
    observed = kind.observe(result)
    if observed is not None and kind.degrees and check.expected is not None:
        # the same angle, the turn nearest the expected one: a yaw of -179.9 is 180.1
        observed = check.expected + (observed - check.expected + 180.0) % 360.0 - 180.0
    if observed is None:
        passed, limit = False, "nothing to measure"
    elif check.max is not None:
        passed, limit = observed <= check.max, f"<= {check.max:g}"
    else:
        tol = check.tolerance or 0.0
        expected = check.expected or 0.0
        passed, limit = abs(observed - expected) <= tol, f"{expected:g} +- {tol:g}"
    return CheckOutcome(check.name, check.kind, observed, limit, bool(passed))


def evaluate(checks: tuple[Check, ...], result: SessionResult) -> tuple[CheckOutcome, ...]:
    return tuple(judge(c, result) for c in checks)
