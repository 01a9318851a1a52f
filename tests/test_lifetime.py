"""A station killed with SIGKILL leaves no embedded scamp-sim and no planning worker behind."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

PARENT = r"""
import sys, time
from concurrent.futures import ProcessPoolExecutor
import multiprocessing as mp, os
from station.session.control.planning_pool import planning_worker_init
from station.runtime.sim_process import SimProcess

with SimProcess("--time-scale", "1") as sim:
    pool = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"),
                               initializer=planning_worker_init, initargs=(os.getpid(),))
    worker = pool.submit(os.getpid).result()
    print(sim._proc.pid, worker, flush=True)
    time.sleep(60)
"""


def _alive(pid: int) -> bool:
    """Running, not a zombie waiting for a parent that is gone."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_children_end_when_the_station_is_killed() -> None:
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    assert parent.stdout is not None
    sim_pid, worker_pid = map(int, parent.stdout.readline().split())
    assert _alive(sim_pid) and _alive(worker_pid)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 15  # a bound on waiting, not a timing claim
    while time.monotonic() < deadline and (_alive(sim_pid) or _alive(worker_pid)):
        time.sleep(0.05)
    assert not _alive(sim_pid), "scamp-sim outlived the killed station"
    assert not _alive(worker_pid), "the planning worker outlived the killed station"
