"""Run a bundled session end to end and read the emulator's ground truth."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from station.session.config import load
from station.session.runner import SessionRunner

SESSIONS = Path(__file__).resolve().parent.parent / "sessions"
# The vehicle's clock twice real time: its 500 ms watchdog is then 250 ms of wall time, which
# a station on this virtual machine (it wakes processes tens of ms late) keeps reliably;
# at 5 a stall now and then trips it, and fast Example (b) swings lose millimetres.
TIME_SCALE = 2


async def run_session(
    name: str, tmp_path: Path, extra_sim_args: tuple[str, ...] = (), time_scale: int = TIME_SCALE
) -> dict:
    session = load(SESSIONS / f"{name}.toml")
    if extra_sim_args:
        from dataclasses import replace

        session = replace(session, sim_args=session.sim_args + extra_sim_args)
    result = await SessionRunner(session, None, tmp_path, time_scale).run()
    assert result.get("ok"), result.get("error")
    return result


def truth(result: dict) -> list[dict]:
    lines = (Path(result["folder"]) / "truth.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines[1:]]


def final_pose(records: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    last = records[-1]
    w, x, y, z = last["q"]
    return np.array(last["p"]), Rotation.from_quat([x, y, z, w]).as_matrix()


def gamma3_deg(r: np.ndarray) -> float:
    return math.degrees(float(Rotation.from_matrix(r).as_euler("XYZ")[2]))


def angle_deg(r: np.ndarray) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2))))
