"""Fly `scamp-station pilot` as a user does, and read what it left: the summary, the
emulator's ground truth, the frames and session.mcap's /pilot channel."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from station.runtime import frame_log
from tests.session_helpers import ROOT


@dataclass
class Flown:
    run: subprocess.CompletedProcess[str]
    folder: Path

    @property
    def text(self) -> str:
        return self.run.stdout + self.run.stderr

    @property
    def summary(self) -> dict:
        return json.loads((self.folder / "summary.json").read_text())

    def truth(self) -> list[dict]:
        return [
            json.loads(line) for line in (self.folder / "truth.jsonl").read_text().splitlines()[1:]
        ]

    def at(self, t: float) -> dict:
        """The vehicle's tick nearest vehicle time t."""
        return min(self.truth(), key=lambda row: abs(row["t"] - t))

    def commands(self) -> list[tuple[float, list[int]]]:
        """Each MOTOR_CMD sent: (vehicle time, commands)."""
        out = []
        for frame in frame_log.records(self.folder):
            if frame["dir"] == "tx" and frame["msg"] == "MOTOR_CMD":
                out.append((frame["vehicle_t"], frame["commands"]))
        return out

    def demands(self) -> list[dict]:
        """session.mcap's /pilot channel."""
        from mcap.reader import make_reader

        with open(self.folder / "session.mcap", "rb") as f:
            return [
                json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/pilot"])
            ]


def script(path: Path, *moments: dict) -> Path:
    """A script file of `moments` ([[at]] tables)."""
    lines = []
    for moment in moments:
        lines.append("[[at]]")
        for key, value in moment.items():
            lines.append(f"{key} = {json.dumps(value)}")
    path.write_text("\n".join(lines) + "\n")
    return path


def fly(tmp_path: Path, *moments: dict, args: tuple[str, ...] = (), name: str = "s") -> Flown:
    """`scamp-station pilot --script` with these moments on the embedded vehicle."""
    out = tmp_path / f"out-{name}"
    file = script(tmp_path / f"{name}.toml", *moments)
    run = subprocess.run(
        [sys.executable, "-m", "station", "pilot", "--script", str(file), "--out", str(out), *args],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    folders = sorted(out.iterdir()) if out.exists() else []
    return Flown(run, folders[-1] if folders else out)


def euler_deg(q: list[float]) -> tuple[float, float, float]:
    """Roll, pitch and heading (degrees) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)


def heading_deg(rows: list[dict]) -> np.ndarray:
    """The vehicle's heading over its ticks, unwrapped (degrees)."""
    return np.degrees(np.unwrap(np.radians([euler_deg(r["q"])[2] for r in rows])))
