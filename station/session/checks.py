"""The pass/fail checks a session file asks for, judged on the station's own measurements."""

from __future__ import annotations

import math
from typing import Any

from .config import Check


def evaluate(checks: tuple[Check, ...], result: dict[str, Any]) -> list[dict[str, Any]]:
    final = result.get("final", {})
    switches = result.get("switches", [])
    out = []
    for c in checks:
        observed: float | None
        if c.kind == "position_error_mm":
            observed = final.get("position_error_mm")
        elif c.kind == "attitude_error_deg":
            observed = final.get("attitude_error_deg")
        elif c.kind == "yaw_deg":
            observed = final.get("net_yaw_deg")
        elif c.kind == "yaw_vs_prediction_deg":  # measured net yaw less the planner's forecast
            plans = result.get("plans") or []
            net = final.get("net_yaw_deg")
            observed = (
                None
                if not plans or net is None
                else (net - math.degrees(plans[0]["predicted_gamma"][2]))
            )
        elif c.kind == "switches":
            observed = float(len(switches))
        elif c.kind == "watchdog_trips":  # each one re-armed by the station
            observed = float(len(result.get("watchdog_trips", [])))
        else:  # switch_latency_ms: from the fault the station injected to its switch
            lat = [
                1000 * (s["time_s"] - s["fault_time_s"])
                for s in switches
                if s.get("fault_time_s") is not None
            ]
            observed = max(lat) if lat else None
        if observed is None:
            passed, limit = False, "nothing to measure"
        elif c.max is not None:
            passed, limit = observed <= c.max, f"<= {c.max:g}"
        else:
            tol = c.tolerance or 0.0
            passed = abs(observed - (c.expected or 0.0)) <= tol
            limit = f"{c.expected:g} +- {tol:g}"
        out.append(
            {
                "name": c.name,
                "kind": c.kind,
                "observed": observed,
                "limit": limit,
                "passed": bool(passed),
            }
        )
    return out
