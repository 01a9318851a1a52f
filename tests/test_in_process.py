"""The embedded vehicle in the station's process (sim://, the default in lockstep) and
scamp-sim in its own process on a pty (--sim-pty) fly each bundled session to the same
truth log, byte for byte, and the same summary but for what the port and the wall clock
decide; and the commands each sends are those pinned before the last refactor."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from station.runtime import frame_log
from station.session.records.view import SessionView
from station.session.runner import SessionRunner
from station.session.spec.config import load
from tests.session_helpers import SESSIONS

pytestmark = pytest.mark.asyncio

# tank-experiment-180 identifies its vehicle first: identify's own tests fly it in process
SAME = [
    "tank-experiment", "park", "park-yaw-failure", "park-yaw-recovery", "large-maneuver",
    "park-stuck",
]  # fmt: skip


# The commands each session sends, pinned (seed 0, lockstep): a change meant to change no
# behaviour (a refactor) leaves these as they are. The commands are 8-bit integers at vehicle
# times on the stream's grid, so a last-bit difference in a float on another CPU (its BLAS
# kernels) does not move them; the truth log, full floats, is held between the two paths of
# one run instead. Pinned at a170192, before issue 25's typed records and health events;
# large-maneuver again when Level 1 came to hold still to measure the current before an
# aimed leg (its first leg now starts 3 s later, the water measured). Every one but
# tank-experiment (Level 1 off) again when Level 1 came to correct from the last leg's
# landing as measured, not from a second measurement a POSE later (5 commands fewer), and
# the aim to count the drift to the landing's POSE exactly (large-maneuver, park-stuck).
PINNED_COMMANDS = {
    "tank-experiment": ("8aead4d14d9bce23", 3032),
    "park": ("072307741fb65d17", 932),
    "park-yaw-failure": ("2ab811b39d045fb3", 4832),
    "park-yaw-recovery": ("6454b59a1552ba85", 2627),
    "large-maneuver": ("f5511fd4bddec0b1", 6957),
    "park-stuck": ("04540876d33550a5", 1537),  # pinned when it was bundled
}


def commands_sent(folder: Path) -> tuple[str, int]:
    """The MOTOR_CMDs a session folder's frame log says the station sent, as a fingerprint
    (the first 16 hex digits of a SHA-256 over their vehicle times and commands) and a count."""
    digest, count = hashlib.sha256(), 0
    for record in frame_log.records(folder):
        if record.get("dir") == "tx" and record.get("msg") == "MOTOR_CMD":
            digest.update(f"{record['vehicle_t']:.4f} {record['commands']}\n".encode())
            count += 1
    return digest.hexdigest()[:16], count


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
    assert commands_sent(in_process.folder) == PINNED_COMMANDS[name]
    assert commands_sent(pty.folder) == PINNED_COMMANDS[name]
    summaries = [json.loads((r.folder / "summary.json").read_text()) for r in (in_process, pty)]
    assert _comparable(summaries[0]) == _comparable(summaries[1])
    assert summaries[0]["vehicle"]["lockstep"] == summaries[1]["vehicle"]["lockstep"]
