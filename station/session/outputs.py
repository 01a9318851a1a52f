"""The session folder: frames.jsonl (written by the link), telemetry.csv, plots, summary."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import protocol as p

from ..planning import se3
from .poses import pose_matrix

if TYPE_CHECKING:
    from .runner import RunState


class SessionOutputs:
    def __init__(self, folder: Path, plot: bool = True) -> None:
        self.folder = folder
        self.plot = plot
        self._csv_file = open(folder / "telemetry.csv", "w", newline="")  # noqa: SIM115
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(
            [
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
            ]
        )
        self.rows: list[list[float]] = []
        self.targets: list[tuple[float, np.ndarray]] = []

    def target(self, x: np.ndarray) -> None:
        t = self.rows[-1][0] if self.rows else 0.0
        self.targets.append((t, se3.gamma(x)))

    def pose(self, msg: p.Pose, state: RunState, command: tuple[int, ...]) -> None:
        g = se3.gamma(pose_matrix(msg))
        row = [
            msg.time_ms / 1000.0,
            state.maneuver_index,
            *msg.position_m,
            *msg.attitude,
            *g,
            *command,
            state.prop_ok,
        ]
        self.rows.append(row)
        self._csv.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in row])
        self._csv_file.flush()

    def close(self, result: dict[str, Any], state: RunState) -> None:
        self._csv_file.close()
        (self.folder / "summary.json").write_text(json.dumps(result, indent=2, default=str))
        lines = [f"session {result['session']}: {'PASS' if result.get('passed') else 'FAIL'}"]
        if "error" in result:
            lines.append(f"error: {result['error']}")
        final = result.get("final")
        if final:
            lines.append(
                f"final pose error {final['position_error_mm']:.3f} mm, "
                f"{final['attitude_error_deg']:.4f} deg; net yaw "
                f"{final['net_yaw_deg']:.2f} deg"
            )
        for c in result.get("checks", []):
            obs = "n/a" if c["observed"] is None else f"{c['observed']:.4g}"
            lines.append(
                f"{'PASS' if c['passed'] else 'FAIL'} {c['name']}: {obs} (limit {c['limit']})"
            )
        for s in result.get("switches", []):
            lines.append(
                f"Level 2 at t={s['time_s']:.3f} s: {s['reason']}: {s['old']} -> {s['new']}"
            )
        trips = result.get("watchdog_trips") or []
        if trips:
            at = ", ".join(f"t={t:.2f} s" for t in trips)
            lines.append(f"watchdog tripped {len(trips)} time(s), each re-armed: {at}")
        link = result.get("link", {})
        lines.append("link: " + ", ".join(f"{k} {v}" for k, v in link.items()))
        j = result.get("jitter_ms", {})
        if j:
            lines.append(
                f"stream jitter (vehicle time): p50 {j['p50']:.2f} ms, p99 "
                f"{j['p99']:.2f} ms, max {j['max']:.2f} ms"
            )
        if self.rows and self.plot:
            try:
                self._plot(result)
            except ImportError:
                lines.append("no session.png: matplotlib is not installed (pip install '.[plot]')")
        (self.folder / "summary.txt").write_text("\n".join(lines) + "\n")
        result["summary_lines"] = lines

    def _plot(self, result: dict[str, Any]) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        data = np.array(self.rows, dtype=float)
        t = data[:, 0] - data[0, 0]
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
        for i in range(6):
            ax1.step(t, data[:, 15 + i], where="post", label=f"prop {i + 1}", linewidth=0.8)
        ax1.set_ylabel("command (8-bit)")
        ax1.legend(ncol=6, fontsize="small", loc="upper right")
        for i in range(6):
            ax2.plot(t, data[:, 9 + i], color=f"C{i}", label=f"$\\gamma_{i + 1}$")
            for _, g in self.targets[-1:]:
                ax2.axhline(g[i], color=f"C{i}", linestyle="--", linewidth=0.7)
        ax2.set_ylabel("measured gamma (world)")
        ax2.set_xlabel("vehicle time since the first POSE (s)")
        ax2.legend(ncol=6, fontsize="small", loc="upper left")
        t0 = data[0, 0]
        for s in result.get("switches", []):
            start = result.get("t_start", t0)
            for ax in (ax1, ax2):
                ax.axvline(s["time_s"] + start - t0, color="red", linestyle=":")
            ax1.annotate(  # at the foot: the legend takes the top
                " Level 2",
                (s["time_s"] + start - t0, ax1.get_ylim()[0]),
                color="red",
                fontsize="small",
                va="bottom",
            )
        ax1.set_title(f"session {result['session']}: commands, and gamma against the target")
        fig.tight_layout()
        fig.savefig(self.folder / "session.png", dpi=100)
        plt.close(fig)
