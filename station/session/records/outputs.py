"""The session folder: frames.bin (written by the link), telemetry.csv, session.mcap
(written by the Foxglove record), the pictures and the summary."""

from __future__ import annotations

import contextlib
import csv
import json
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TextIO

import numpy as np

import protocol as p

from ...planning import se3
from ...planning.poses import pose_matrix
from ..spec.result import Ending
from .folder import draw_pictures
from .folder_writes import FolderWrites

if TYPE_CHECKING:
    from ..spec.result import SessionResult


class RowState(Protocol):
    """What a telemetry row says of the flight besides the POSE: the maneuver under way
    (0: none, as in a hand flight) and the props' health."""

    @property
    def maneuver_index(self) -> int: ...

    @property
    def prop_ok(self) -> int: ...


TELEMETRY_COLUMNS = (
    "vehicle_t",
    "maneuver",
    "x",
    "y",
    "z",
    "qw",
    "qx",
    "qy",
    "qz",
    *(f"gamma{i}" for i in range(1, 7)),
    *(f"cmd{i}" for i in range(1, 7)),
    "prop_ok",
    # the maneuver's target, as the session states it (world position) and its attitude
    "target_x",
    "target_y",
    "target_z",
    "target_gamma1",
    "target_gamma2",
    "target_gamma3",
    # the leg's goal: an intermediate target point, or the maneuver's target on its last leg
    "leg_x",
    "leg_y",
    "leg_z",
)


def summary_lines(result: SessionResult) -> list[str]:
    """summary.txt: the verdict, the final pose, the checks, the events that matter."""
    infeasible = result.ended is Ending.INFEASIBLE
    verdict = "INFEASIBLE" if infeasible else "PASS" if result.passed else "FAIL"
    lines = [f"session {result.session}: {verdict}"]
    if infeasible:
        lines.append(f"physics forbids the run (not a failure of the station's): {result.error}")
    elif result.error is not None:
        lines.append(f"error: {result.error}")
    final = result.final
    if final is not None:
        lines.append(
            f"final pose error {final.position_error_mm:.3f} mm, "
            f"{final.attitude_error_deg:.4f} deg; net yaw {final.net_yaw_deg:.2f} deg"
            + (
                f" (at t={final.pose_time_s:.2f} s, the landing: measured "
                f"{final.referred_back_s:.2f} s later and referred back along the drift)"
                if final.referred_back_s
                else ""
            )
        )
    for c in result.checks:
        obs = "n/a" if c.observed is None else f"{c.observed:.4g}"
        lines.append(f"{'PASS' if c.passed else 'FAIL'} {c.name}: {obs} (limit {c.limit})")
    for s in result.switches:
        lines.append(f"Level 2 at t={s.time_s:.3f} s: {s.reason}: {s.old} -> {s.new}")
    trips = result.watchdog_trips
    if trips:
        at = ", ".join(f"t={t:.2f} s" for t in trips)
        lines.append(f"watchdog tripped {len(trips)} time(s), each re-armed: {at}")
    seen = result.props_seen
    if seen is not None and seen.warning is not None:
        lines.append(f"note: {seen.warning}")
    for stop in result.level1_stops:
        lines.append(f"Level 1 ended outside its tolerance at t={stop.t:.2f} s: {stop.why}")
    lines.append("link: " + ", ".join(f"{k} {v}" for k, v in result.link.items()))
    j, clock = result.jitter_ms, result.clock
    if clock is not None and clock.kind == "lockstep":
        # each command goes out on its tick of vehicle time: there is no lateness to measure
        lines.append(
            f"clock: lockstep, {clock.vehicle_s or 0.0:.1f} s of vehicle time; "
            "every command sent on its tick (no stream jitter in lockstep)"
        )
    elif j:
        scale = "?" if clock is None or clock.time_scale is None else f"{clock.time_scale:g}"
        lines.append(
            f"stream jitter (vehicle time, real time x{scale}): p50 {j['p50']:.2f} ms, "
            f"p99 {j['p99']:.2f} ms, max {j['max']:.2f} ms"
        )
    return lines


class SessionOutputs:
    """The files the station writes at the end, and telemetry.csv as it goes. A write that
    fails (a full disk) is handed to `writes`, and the summary is still printed."""

    def __init__(self, folder: Path, writes: FolderWrites, plot: bool = True) -> None:
        self.folder = folder
        self.plot = plot
        self.writes = writes
        self._csv_file: TextIO | None = open(  # noqa: SIM115
            folder / "telemetry.csv", "w", newline=""
        )
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(TELEMETRY_COLUMNS)
        self.poses = 0
        self._target: list[float | str] = [""] * 6
        self._leg: list[float | str] = [""] * 3

    def target(self, x: np.ndarray) -> None:
        """The maneuver's target (a world pose), written beside each POSE from now on."""
        self._target = [*(float(v) for v in x[:3, 3]), *(float(v) for v in se3.gamma(x)[:3])]

    def leg(self, x: np.ndarray) -> None:
        """The leg's goal (a world pose), written beside each POSE from now on."""
        self._leg = [float(v) for v in x[:3, 3]]

    def pose(self, msg: p.Pose, state: RowState, command: tuple[int, ...]) -> None:
        g = se3.gamma(pose_matrix(msg))
        row = [
            msg.time_ms / 1000.0,
            state.maneuver_index,
            *msg.position_m,
            *msg.attitude,
            *g,
            *command,
            state.prop_ok,
            *self._target,
            *self._leg,
        ]
        self.poses += 1
        if self._csv_file is None:
            return
        try:
            self._csv.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in row])
            self._csv_file.flush()
        except OSError as err:
            self._close_csv()
            self.writes.fail("telemetry.csv", err)

    def _close_csv(self) -> None:
        out, self._csv_file = self._csv_file, None
        if out is not None:
            with contextlib.suppress(OSError):
                out.close()

    async def close(
        self, result: SessionResult, draw: Callable[[Path], Awaitable[object]] | None = None
    ) -> tuple[str, ...]:
        """summary.json, the pictures and summary.txt; the summary's lines for the terminal,
        also when the folder takes none of them. `draw`: how the pictures are drawn from the
        folder once summary.json is in it (the session's planning worker, which loaded
        matplotlib while the session flew); by default here."""
        self._close_csv()
        summary = result.summary()
        lines = summary_lines(result)
        try:
            (self.folder / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
            if self.poses and self.plot:
                try:
                    if draw is None:
                        draw_pictures(self.folder)
                    else:
                        await draw(self.folder)
                except ImportError:
                    lines.append(
                        "no session.png: matplotlib is not installed (pip install '.[plot]')"
                    )
            (self.folder / "summary.txt").write_text("\n".join(lines) + "\n")
        except OSError as err:
            self.writes.fail("the summary and pictures", err)
            lines.append(f"the folder took no summary: {err.strerror or err}")
        return tuple(lines)
