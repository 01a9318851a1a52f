"""The planning worker's priority: the station's own in lockstep, where vehicle time stands
still while a plan is computed (a worker niced beside busy neighbours stalled the whole
session); PLANNING_NICENESS below it in real time, where the stream must keep the CPU."""

import os

from station.session.control.planning_pool import PLANNING_NICENESS, new_planning_pool
from station.session.runner import SessionRunner
from station.session.spec.config import load
from tests.session_helpers import SESSIONS


def _worker_niceness(pool) -> int:
    pool.submit(int).result()  # the worker has taken everything asked of it before
    (pid,) = pool._processes  # one worker process
    return os.getpriority(os.PRIO_PROCESS, pid)


def test_the_planning_worker_starts_at_the_stations_priority() -> None:
    pool = new_planning_pool()
    try:
        assert _worker_niceness(pool) == os.getpriority(os.PRIO_PROCESS, 0)
    finally:
        pool.shutdown()


def test_a_session_in_real_time_lowers_its_planning_worker(tmp_path) -> None:
    runner = SessionRunner(load(SESSIONS / "park.toml"), None, tmp_path, time_scale=2)
    try:
        own = os.getpriority(os.PRIO_PROCESS, 0)
        assert _worker_niceness(runner.pool) == own
        runner._yield_planning_to_stream()  # what the session does on meeting a real-time vehicle
        assert _worker_niceness(runner.pool) == min(own + PLANNING_NICENESS, 19)
    finally:
        runner.pool.shutdown()
