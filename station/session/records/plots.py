"""The session's pictures, drawn from what its folder holds (so `scamp-station show` draws
them again for any folder, one of a crashed session too):

- session.png: each pair's commands, the attitude and the position against the targets and
  their tolerance bands, over vehicle time; each Level 2 switch and each Level 1
  correction marked and numbered, and where the session was cut short;
- path.png: what the session is about. A session that moves the vehicle: its path from
  above in millimetres, measured (POSE, on top) and true (the emulator's truth log), the
  start and the end with their headings, each target with Level 1's tolerance circle, the
  water current as an arrow, the Level 2 switches. A session of rotations only (the tank
  experiments) does not move it: its attitude against time instead, the target's yaw and
  its band.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scamp_cli.json_documents import JsonObject, array, number, table, text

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
    leg_position: np.ndarray | None = None  # (n, 3), each leg's goal (NaN: no leg yet)

    @property
    def empty(self) -> bool:
        return len(self.t) == 0


@dataclass
class Marks:
    """What the summary and the session file add to the pictures (all vehicle time)."""

    switch_times: list[float] = field(default_factory=list)  # each Level 2 switch's
    ended: str | None = None
    end_t: float | None = None
    title: str = ""
    corrections: list[float] = field(default_factory=list)  # when each Level 1 one began
    tolerance_mm: float | None = None  # Level 1's, where it corrects
    tolerance_deg: float | None = None
    current_mm_s: tuple[float, float, float] | None = None  # the water's, world frame


def marks_from(summary: JsonObject | None, name: str, telemetry: Telemetry) -> Marks:
    """The marks a session folder's summary.json gives its pictures (a summary from an older
    version gives what it has)."""
    end = float(telemetry.t[-1]) if not telemetry.empty else None
    if summary is None:  # the session never wrote its summary: it crashed
        return Marks([], "crashed", end, f"session {name} (no summary: it did not finish)")
    verdict = "PASS" if summary.get("passed") is True else "FAIL"
    switch_times = [
        t
        for s in array(summary, "switches")
        if isinstance(s, Mapping) and (t := number(s.get("time_s"))) is not None
    ]
    corrections = [t for v in array(summary, "correction_times") if (t := number(v)) is not None]
    current = [
        t for v in array(table(summary, "final"), "current_mm_s") if (t := number(v)) is not None
    ]
    return Marks(
        switch_times,
        text(summary.get("ended")),
        end,
        f"session {text(summary.get('session')) or name}: {verdict}",
        corrections=corrections,
        current_mm_s=(current[0], current[1], current[2]) if len(current) == 3 else None,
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
        leg_position=cols("leg_x", "leg_y", "leg_z"),
    )


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _mark(axes: Sequence[Any], marks: Marks) -> None:
    """On every panel: each Level 2 switch (red, numbered on the top panel), each Level 1
    correction (grey, numbered), and a cut-short end (black)."""
    for k, at in enumerate(marks.switch_times, 1):
        for ax in axes:
            ax.axvline(at, color="red", linestyle=":", label="Level 2" if k == 1 else None)
        axes[0].annotate(
            f"L2 #{k}", (at, 1.0), xycoords=("data", "axes fraction"),
            color="red", fontsize="small", ha="left", va="bottom",
        )  # fmt: skip
    for k, t in enumerate(marks.corrections, 1):
        for ax in axes:
            ax.axvline(t, color="0.45", linestyle="--", linewidth=0.8,
                       label="Level 1 correction" if k == 1 else None)  # fmt: skip
        axes[0].annotate(
            f"L1 #{k}", (t, 1.0), xycoords=("data", "axes fraction"),
            color="0.35", fontsize="small", ha="right", va="bottom",
        )  # fmt: skip
    if marks.ended in ENDINGS_CUT_SHORT and marks.end_t is not None:
        for ax in axes:
            ax.axvline(marks.end_t, color="black", linewidth=1.5, label=f"cut short: {marks.ended}")


def _against_target(
    ax: Any,
    t: np.ndarray,
    measured: np.ndarray,
    target: np.ndarray,
    names: Sequence[str],
    tolerance: float | None,
) -> None:
    """Three measured axes, each beside its target (dashed, in the same colour) and the
    target's tolerance band (shaded), where there is one."""
    for i, colour in enumerate(AXIS_COLOURS):
        ax.plot(t, measured[:, i], color=colour, label=names[i])
        short = names[i].split()[0]
        ax.plot(
            t, target[:, i], color=colour, linestyle="--", linewidth=0.8, label=f"target {short}"
        )
        if tolerance is not None:
            ax.fill_between(t, target[:, i] - tolerance, target[:, i] + tolerance,
                            color=colour, alpha=0.12, linewidth=0)  # fmt: skip


def session_figure(telemetry: Telemetry, marks: Marks, out: Path) -> None:
    _save(session_drawing(telemetry, marks), out)


def _save(fig: Any, out: Path) -> None:
    fig.savefig(out, dpi=100)
    pyplot().close(fig)


def session_drawing(telemetry: Telemetry, marks: Marks) -> Any:
    """session.png's figure (a matplotlib Figure, left open)."""
    plt = pyplot()
    fig, axes = plt.subplots(
        5, 1, figsize=(11, 12), sharex=True, gridspec_kw={"height_ratios": [1, 1, 1, 2, 2]}
    )
    # room on the right for the legends (constrained layout finds it too, at twice the time)
    fig.subplots_adjust(left=0.08, right=0.8, top=0.95, bottom=0.05, hspace=0.15)
    t = telemetry.t
    pair_axes, (ax_att, ax_pos) = axes[:3], axes[3:]
    for pair, ax in enumerate(pair_axes):  # a pair's two props apart from the others'
        for i in (2 * pair, 2 * pair + 1):
            colour, style = PROP_STYLES[i]
            ax.step(t, telemetry.commands[:, i], where="post", color=colour, linestyle=style,
                    linewidth=1.0, label=f"prop {i + 1}")  # fmt: skip
        ax.set_ylabel(f"pair {pair + 1}\n(8-bit units)")
    attitude = ("roll $\\gamma_1$", "pitch $\\gamma_2$", "yaw $\\gamma_3$")
    _against_target(ax_att, t, telemetry.attitude_deg, telemetry.target_attitude_deg, attitude,
                    marks.tolerance_deg)  # fmt: skip
    ax_att.set_ylabel("attitude (deg, world)")
    tolerance_m = None if marks.tolerance_mm is None else marks.tolerance_mm / 1000
    _against_target(ax_pos, t, telemetry.position, telemetry.target_position, ("x", "y", "z"),
                    tolerance_m)  # fmt: skip
    ax_pos.set_ylabel("position (m, world)")
    ax_pos.set_xlabel("vehicle time (s)")
    _mark(axes, marks)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")  # off the data
    bands = "" if marks.tolerance_mm is None else ", shaded: Level 1's tolerance"
    axes[0].set_title(f"{marks.title}: commands by pair, attitude and position against the "
                      f"targets{bands}", fontsize="medium", pad=14)  # fmt: skip
    return fig


def rotation_only(telemetry: Telemetry) -> bool:
    """The session's targets never ask the vehicle to move (the tank experiments): every
    target position is where it started."""
    if telemetry.empty:
        return False
    targets = telemetry.target_position[np.isfinite(telemetry.target_position[:, 0])]
    return bool(len(targets)) and bool(np.abs(targets - telemetry.position[0]).max() < 1e-6)


def path_figure(
    telemetry: Telemetry,
    truth: np.ndarray | None,
    marks: Marks,
    out: Path,
) -> None:
    """What the session is about: its path from above, or, for a session of rotations
    only, its attitude against time (the module's docstring)."""
    _save(path_drawing(telemetry, truth, marks), out)


def path_drawing(telemetry: Telemetry, truth: np.ndarray | None, marks: Marks) -> Any:
    """path.png's figure (a matplotlib Figure, left open)."""
    if rotation_only(telemetry):
        return _attitude_drawing(telemetry, marks)
    plt = pyplot()
    mm = 1000.0
    x, y = telemetry.position[:, 0] * mm, telemetry.position[:, 1] * mm
    targets = _distinct_targets(telemetry) * mm
    drawn = [np.column_stack([x, y]), targets[:, :2]]
    if truth is not None and len(truth):
        drawn.append(truth[:, 1:3] * mm)
    points = np.vstack([d for d in drawn if len(d)]) if len(x) else np.zeros((1, 2))
    lo, hi = np.nanmin(points, axis=0), np.nanmax(points, axis=0)
    tol = marks.tolerance_mm or 0.0
    span = np.maximum(hi - lo, 2 * tol + 1.0)
    pad = 0.12 * span.max()
    lo, hi = (lo + hi) / 2 - span / 2 - pad, (lo + hi) / 2 + span / 2 + pad
    # the figure takes the path's shape: equal axes with no half of it blank
    aspect = float(np.clip((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.35, 2.5))
    fig, ax = plt.subplots(figsize=(6.0 + 3.0, 6.0 * aspect + 1.2))
    fig.subplots_adjust(left=0.12, right=0.66, top=0.92, bottom=0.1)
    if truth is not None and len(truth):
        ax.plot(truth[:, 1] * mm, truth[:, 2] * mm, color="0.55", linestyle="--",
                linewidth=1.0, label="true (truth log)", zorder=2)  # fmt: skip
    ax.plot(x, y, color="tab:blue", linewidth=1.8, label="measured (POSE)", zorder=3)
    arrow = 0.07 * float(span.max() + 2 * pad)
    for i, (marker, words) in enumerate(((0, "start"), (-1, "end"))):
        if not len(x):
            break
        heading = math.radians(float(telemetry.attitude_deg[marker, 2]))
        ax.plot(x[marker], y[marker], "o" if i == 0 else "s", color="tab:blue", markersize=8,
                zorder=4, label=f"{words}, its heading")  # fmt: skip
        ax.annotate("", (x[marker] + arrow * math.cos(heading),
                         y[marker] + arrow * math.sin(heading)), (x[marker], y[marker]),
                    arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 1.5},
                    zorder=4)  # fmt: skip
    for k, (tx, ty, _) in enumerate(targets, 1):
        final = k == len(targets)
        ax.plot(tx, ty, "*", markersize=14 if final else 10, color="tab:green", zorder=5,
                label=("target" if final else None) if k != 1 or final else
                "intermediate targets")  # fmt: skip
        if tol:
            ax.add_patch(plt.Circle((tx, ty), tol, fill=False, color="tab:green",
                                    linestyle=":", zorder=5))  # fmt: skip
        ax.annotate(f" {k}", (tx, ty), color="tab:green")
    for k, at in enumerate(marks.switch_times, 1):
        i = int(np.searchsorted(telemetry.t, at))
        if 0 <= i < len(x):
            ax.plot(x[i], y[i], "X", color="red", markersize=10, zorder=6,
                    label="Level 2 switch" if k == 1 else None)  # fmt: skip
            ax.annotate(f" L2 #{k}", (x[i], y[i]), color="red", fontsize="small")
    if marks.ended in ENDINGS_CUT_SHORT and len(x):
        ax.plot(x[-1], y[-1], "s", color="black", label=f"cut short: {marks.ended}")
    current = marks.current_mm_s
    if current is not None and math.hypot(current[0], current[1]) > 0.05:
        speed = math.hypot(current[0], current[1])
        cx, cy = lo[0] + 0.1 * (hi[0] - lo[0]), hi[1] - 0.1 * (hi[1] - lo[1])
        ax.annotate(
            "",
            (cx + arrow * current[0] / speed, cy + arrow * current[1] / speed),
            (cx, cy),
            arrowprops={"arrowstyle": "-|>", "color": "tab:cyan", "lw": 2.5},
        )
        ax.annotate(f"current {speed:.1f} mm/s", (cx, cy), color="tab:cyan",
                    xytext=(0, -14), textcoords="offset points", fontsize="small")  # fmt: skip
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (mm, world)")
    ax.set_ylabel("y (mm, world)")
    ax.grid(alpha=0.3)
    circles = f"; circles: Level 1's {tol:g} mm" if tol else ""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small",
              title=f"from above{circles}", title_fontsize="small")  # fmt: skip
    ax.set_title(f"{marks.title}: the path from above", fontsize="medium")
    return fig


def _attitude_drawing(telemetry: Telemetry, marks: Marks) -> Any:
    """A session of rotations only: yaw, roll and pitch against time, each beside its
    target and its band (Level 1's tolerance)."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    fig.subplots_adjust(left=0.1, right=0.8, top=0.93, bottom=0.08, hspace=0.12)
    t = telemetry.t
    band = marks.tolerance_deg
    for ax, (i, name) in zip(axes, ((2, "yaw"), (0, "roll"), (1, "pitch")), strict=True):
        colour = AXIS_COLOURS[i]
        target = telemetry.target_attitude_deg[:, i]
        ax.plot(t, telemetry.attitude_deg[:, i], color=colour, label=f"{name} (measured)")
        ax.plot(t, target, color=colour, linestyle="--", linewidth=0.9, label=f"target {name}")
        if band is not None:
            ax.fill_between(t, target - band, target + band, color=colour, alpha=0.15,
                            linewidth=0, label=f"+-{band:g} deg (Level 1)")  # fmt: skip
        ax.set_ylabel(f"{name} (deg, world)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    _mark(axes, marks)
    axes[-1].set_xlabel("vehicle time (s)")
    axes[0].set_title(f"{marks.title}: rotations only, so its attitude (the vehicle does not "
                      "move)", fontsize="medium", pad=14)  # fmt: skip
    return fig


def _distinct_targets(telemetry: Telemetry) -> np.ndarray:
    """Each target the session set, once, in order: every leg's goal where telemetry.csv
    has them (the intermediate target points, then the maneuver's target), else the
    maneuvers' targets."""
    out: list[np.ndarray] = []
    legs = telemetry.leg_position
    rows = legs if legs is not None and np.isfinite(legs).any() else telemetry.target_position
    for row in rows:
        if np.isfinite(row).all() and (not out or not np.allclose(out[-1], row)):
            out.append(row)
    return np.array(out) if out else np.zeros((0, 3))
