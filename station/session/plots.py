"""The session's pictures, drawn from what its folder holds (so `scamp-station show` draws
them again for any folder, one of a crashed session too):

- session.png: the commands, the attitude and the position against the targets, over
  vehicle time, Level 2 switches marked, and where the session was cut short;
- path.png: the path seen from above, measured (POSE) and true (the emulator's truth log),
  with the target points and the Level 2 switches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

# six props told apart in colour and in line style, so that props driven alike stay visible
PROP_STYLES = (
    ("tab:blue", "-"),
    ("tab:orange", "--"),
    ("tab:green", "-."),
    ("tab:red", ":"),
    ("tab:purple", (0, (5, 1, 1, 1))),
    ("tab:brown", (0, (1, 2))),
)
AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")
ENDINGS_CUT_SHORT = ("stopped", "link-failed", "interrupted", "crashed")


@dataclass
class Telemetry:
    """telemetry.csv as arrays: one row per POSE."""

    t: np.ndarray
    position: np.ndarray  # (n, 3) world, m
    attitude_deg: np.ndarray  # (n, 3) gamma1..3 in degrees
    commands: np.ndarray  # (n, 6) the command being streamed at each POSE
    target_position: np.ndarray  # (n, 3), NaN before the first target
    target_attitude_deg: np.ndarray  # (n, 3)
    maneuver: np.ndarray

    @property
    def empty(self) -> bool:
        return len(self.t) == 0


@dataclass
class Marks:
    """What the summary adds to the pictures (all vehicle time)."""

    switches: list[dict[str, Any]] = field(default_factory=list)
    ended: str | None = None
    end_t: float | None = None
    title: str = ""


def marks_from(summary: dict[str, Any] | None, name: str, telemetry: Telemetry) -> Marks:
    if summary is None:  # the session never wrote its summary: it crashed
        end = float(telemetry.t[-1]) if not telemetry.empty else None
        return Marks([], "crashed", end, f"session {name} (no summary: it did not finish)")
    verdict = "PASS" if summary.get("passed") else "FAIL"
    end = float(telemetry.t[-1]) if not telemetry.empty else None
    return Marks(
        list(summary.get("switches") or []),
        summary.get("ended"),
        end,
        f"session {summary.get('session', name)}: {verdict}",
    )


def _columns(header: Sequence[str], rows: list[list[str]], names: Sequence[str]) -> np.ndarray:
    """The named columns as floats; NaN where a row has no value, and for a column the
    file does not have (a folder from before it was written)."""
    index = [header.index(n) if n in header else -1 for n in names]
    out = np.full((len(rows), len(names)), np.nan)
    for i, row in enumerate(rows):
        for j, k in enumerate(index):
            if 0 <= k < len(row) and row[k] != "":
                out[i, j] = float(row[k])
    return out


def telemetry_from(header: Sequence[str], rows: list[list[str]]) -> Telemetry:
    def cols(*names: str) -> np.ndarray:
        return _columns(header, rows, names)

    return Telemetry(
        t=cols("vehicle_t")[:, 0],
        position=cols("x", "y", "z"),
        attitude_deg=np.degrees(cols("gamma1", "gamma2", "gamma3")),
        commands=cols(*(f"cmd{i}" for i in range(1, 7))),
        target_position=cols("target_x", "target_y", "target_z"),
        target_attitude_deg=np.degrees(cols("target_gamma1", "target_gamma2", "target_gamma3")),
        maneuver=cols("maneuver")[:, 0],
    )


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _mark(axes: Sequence[Any], marks: Marks) -> None:
    """Level 2 switches (red dotted) and a cut-short end (black) on every panel."""
    for k, s in enumerate(marks.switches):
        for ax in axes:
            ax.axvline(s["time_s"], color="red", linestyle=":", label="Level 2" if k == 0 else None)
    if marks.ended in ENDINGS_CUT_SHORT and marks.end_t is not None:
        for ax in axes:
            ax.axvline(marks.end_t, color="black", linewidth=1.5, label=f"cut short: {marks.ended}")


def _against_target(
    ax: Any, t: np.ndarray, measured: np.ndarray, target: np.ndarray, names: Sequence[str]
) -> None:
    """Three measured axes, each beside its target (dashed, in the same colour)."""
    for i, colour in enumerate(AXIS_COLOURS):
        ax.plot(t, measured[:, i], color=colour, label=names[i])
        short = names[i].split()[0]
        ax.plot(
            t, target[:, i], color=colour, linestyle="--", linewidth=0.8, label=f"target {short}"
        )


def session_figure(telemetry: Telemetry, marks: Marks, out: Path) -> None:
    plt = _pyplot()
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(11, 9), sharex=True)
    # room on the right for the legends (constrained layout finds it too, at twice the time)
    fig.subplots_adjust(left=0.08, right=0.83, top=0.95, bottom=0.06, hspace=0.12)
    t = telemetry.t
    for i, (colour, style) in enumerate(PROP_STYLES):
        ax1.step(
            t,
            telemetry.commands[:, i],
            where="post",
            color=colour,
            linestyle=style,
            linewidth=1.0,
            label=f"prop {i + 1}",
        )
    ax1.set_ylabel("command (8-bit units)")
    attitude = ("roll $\\gamma_1$", "pitch $\\gamma_2$", "yaw $\\gamma_3$")
    _against_target(ax2, t, telemetry.attitude_deg, telemetry.target_attitude_deg, attitude)
    ax2.set_ylabel("attitude (deg, world)")
    _against_target(ax3, t, telemetry.position, telemetry.target_position, ("x", "y", "z"))
    ax3.set_ylabel("position (m, world)")
    ax3.set_xlabel("vehicle time (s)")
    _mark((ax1, ax2, ax3), marks)
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")  # off the data
    ax1.set_title(f"{marks.title}: commands, attitude and position against the targets")
    fig.savefig(out, dpi=100)
    plt.close(fig)


def path_figure(
    telemetry: Telemetry,
    truth: np.ndarray | None,
    marks: Marks,
    out: Path,
) -> None:
    """The path from above (x, y in the world frame): measured, true, the target points
    and where Level 2 switched."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 7))
    fig.subplots_adjust(left=0.1, right=0.74, top=0.94, bottom=0.08)
    scale, unit = _unit(telemetry, truth)
    x, y = telemetry.position[:, 0] * scale, telemetry.position[:, 1] * scale
    ax.plot(x, y, color="tab:blue", label="measured (POSE)")
    if truth is not None and len(truth):
        ax.plot(
            truth[:, 1] * scale,
            truth[:, 2] * scale,
            color="black",
            linestyle="--",
            linewidth=0.9,
            label="true (truth log)",
        )
    if len(x):
        ax.plot(x[0], y[0], "o", color="tab:blue", label="start")
    targets = _distinct_targets(telemetry)
    if len(targets):
        ax.plot(
            targets[:, 0] * scale,
            targets[:, 1] * scale,
            "*",
            markersize=14,
            color="tab:green",
            label="target points",
        )
        for k, (tx, ty) in enumerate(targets[:, :2] * scale, 1):
            ax.annotate(f" {k}", (tx, ty), color="tab:green")
    for k, s in enumerate(marks.switches):
        i = int(np.searchsorted(telemetry.t, s["time_s"]))
        if 0 <= i < len(x):
            ax.plot(
                x[i], y[i], "X", color="red", markersize=10, label="Level 2" if k == 0 else None
            )
    if marks.ended in ENDINGS_CUT_SHORT and len(x):
        ax.plot(x[-1], y[-1], "s", color="black", label=f"cut short: {marks.ended}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x ({unit}, world)")
    ax.set_ylabel(f"y ({unit}, world)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    ax.set_title(f"{marks.title}: the path from above")
    fig.savefig(out, dpi=100)
    plt.close(fig)


def _unit(telemetry: Telemetry, truth: np.ndarray | None) -> tuple[float, str]:
    """Metres for a path of 10 cm or more, else millimetres."""
    spans = [np.ptp(telemetry.position[:, :2], axis=0).max()] if not telemetry.empty else [0.0]
    if not telemetry.empty and np.isfinite(telemetry.target_position).any():
        finite = telemetry.target_position[np.isfinite(telemetry.target_position[:, 0])]
        spans.append(float(np.abs(finite[:, :2] - telemetry.position[0, :2]).max()))
    span = max(float(s) for s in spans if math.isfinite(s))
    return (1.0, "m") if span >= 0.1 else (1000.0, "mm")


def _distinct_targets(telemetry: Telemetry) -> np.ndarray:
    """Each target the session set, once, in order."""
    out: list[np.ndarray] = []
    for row in telemetry.target_position:
        if np.isfinite(row).all() and (not out or not np.allclose(out[-1], row)):
            out.append(row)
    return np.array(out) if out else np.zeros((0, 3))
