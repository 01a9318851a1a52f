"""The embedded vehicle in the station's process (sim://, the default in lockstep) and
scamp-sim in its own process on a pty (--sim-pty) fly each bundled session to the same
truth log, byte for byte, and the same summary but for what the port and the wall clock
decide."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from station.session.records.view import SessionView
from station.session.runner import SessionRunner
from station.session.spec.config import load
from tests.session_helpers import SESSIONS

pytestmark = pytest.mark.asyncio

# tank-experiment-180 identifies its vehicle first: identify's own tests fly it in process
SAME = ["tank-experiment", "park", "park-yaw-failure", "park-yaw-recovery", "large-maneuver"]


def _comparable(summary: dict) -> dict:
    """The summary less the port, the folder, the wall clock's fields, and the bytes the
    station's flush cut before the first frame (a pty's vehicle runs in real time until it
    is engaged)."""
    skip = {"port", "folder", "tick_jitter_ms", "late_ticks", "dropped_bytes", "vehicle"}
    if isinstance(summary, dict):
        return {k: _comparable(v) for k, v in summary.items() if "wall" not in k and k not in skip}
    if isinstance(summary, list):
        return [_comparable(v) for v in summary]
    return summary


@pytest.mark.parametrize("name", SAME)
async def test_in_process_and_pty_fly_the_same_session(name: str, tmp_path: Path) -> None:
    session = load(SESSIONS / f"{name}.toml")
    results = {}
    for sim_pty in (False, True):
        runner = SessionRunner(session, None, tmp_path / str(sim_pty), sim_pty=sim_pty,
                               view=SessionView(name, quiet=True), plot=False)  # fmt: skip
        results[sim_pty] = await runner.run()
    in_process, pty = results[False], results[True]
    assert in_process.port.startswith("sim://") and pty.port.startswith("/dev/")
    assert in_process.passed == pty.passed
    truth = (in_process.folder / "truth.jsonl").read_bytes()
    assert len(truth.splitlines()) > 500
    assert truth == (pty.folder / "truth.jsonl").read_bytes()
    summaries = [json.loads((r.folder / "summary.json").read_text()) for r in (in_process, pty)]
    assert _comparable(summaries[0]) == _comparable(summaries[1])
    assert summaries[0]["vehicle"]["lockstep"] == summaries[1]["vehicle"]["lockstep"]
