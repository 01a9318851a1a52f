"""What a campaign records of each run: a flat row read off the session's summary."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, TypeAlias

from scamp_cli.json_documents import JsonValue

if TYPE_CHECKING:
    from ..session.spec.result import SessionResult

#: one run's line of the campaign's table: its draws (as the campaign file gives them), its
#: metrics, `passed`, the checks that failed it, `error`
Row: TypeAlias = dict[str, JsonValue]

#: metric -> what it is; with "check.NAME" (each check's observed value) and
#: "check.NAME.passed" for every check of the base session
METRICS = {
    "position_error_mm": "final position error against the target (measured)",
    "attitude_error_deg": "final attitude error against the target (measured)",
    "net_yaw_deg": "net yaw from start to end (measured)",
    "switches": "Level 2 switches",
    "watchdog_trips": "watchdog trips, each re-armed",
    "corrections": "Level 1 corrections",
    "lost": "frames lost on the link (by SEQ)",
    "crc_errors": "frames with a bad CRC at the station",
    "undecodable": "frames with a good CRC the station could not read",
}


def _number(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else math.nan


def decided(result: SessionResult, decide: tuple[str, ...] = ()) -> tuple[bool, str]:
    """Whether the run passed as its campaign decides (the checks named in `decide`, by name
    or kind; all of them when empty), and the names of those of them that failed, one
    string ("; " between). A run that stopped short of its end passed nothing."""
    deciding = [c for c in result.checks if not decide or c.name in decide or c.kind in decide]
    failing = "; ".join(c.name or c.kind for c in deciding if not c.passed)
    return result.ok and not failing, failing


def row_of(
    result: SessionResult, wanted: tuple[str, ...] = (), decide: tuple[str, ...] = ()
) -> Row:
    """The run's metrics (all of them, or those `wanted`), the vehicle seconds it flew,
    `passed` as `decide` says (`decided`), the checks that failed it, and `error`."""
    final, link = result.final, result.link
    values: Row = {
        "position_error_mm": _number(final and final.position_error_mm),
        "attitude_error_deg": _number(final and final.attitude_error_deg),
        "net_yaw_deg": _number(final and final.net_yaw_deg),
        "switches": float(len(result.switches)),
        "watchdog_trips": float(len(result.watchdog_trips)),
        "corrections": float(result.corrections),
        "lost": _number(link.get("lost")),
        "crc_errors": _number(link.get("crc_errors")),
        "undecodable": _number(link.get("undecodable")),
    }
    for check in result.checks:
        values[f"check.{check.name}"] = _number(check.observed)
        values[f"check.{check.name}.passed"] = check.passed
    if wanted:
        values = {
            k: v
            for k, v in values.items()
            if k in wanted or any(k == w or k.startswith(w + ".") for w in wanted)
        }
    passed, failing = decided(result, decide)
    return values | {
        "vehicle_s": _number(result.clock.vehicle_s if result.clock is not None else None),
        # the feasibility verdict: "infeasible" when physics forbade the run (it is not
        # counted as failed), else "feasible"
        "verdict": "infeasible" if result.verdict and not result.verdict.feasible else "feasible",
        "passed": passed,
        "failed_checks": failing,
        "error": result.error or "",
    }
