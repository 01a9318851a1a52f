"""The planning worker: one process that computes legs (scipy and numpy, seconds of CPU)
beside the station's event loop, ends with the station and leaves stop signals to it.

On Linux it is forked from the station, started from its main thread before the station
opens its link: it has at once every module the station imported (a spawned worker
started a second interpreter and imported the planner again: 0.5 s of CPU a session run
as `python -m station`, 0.6 to 0.8 s from the `scamp-station` script, whose imports a
spawned child makes again; benchmarks/bench_planning_worker.py), and no file of the
link's is open to be inherited. The station's only other threads then are numpy's BLAS
workers, which OpenBLAS stops before a fork and starts again where they are next used
(Python 3.12 and later warn of a fork with threads: a DeprecationWarning, hidden by
default). Elsewhere, or from a thread other than the main one (a Dask worker's, a
test's), it is spawned."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import threading
from concurrent.futures import ProcessPoolExecutor

from ...runtime.lifetime import (
    end_with_parent,
    ignore_stop_signals,
    name_process,
    stop_signals_blocked,
)

PLANNER_NAME = "scamp-planner"  # the worker's name in ps and /proc/PID/comm
PLANNING_NICENESS = 10  # how far below the station a real-time session's planning runs


def new_planning_pool() -> ProcessPoolExecutor:
    """One planning worker process, started now, at the station's priority (a session in
    real time lowers it: `_yield_planning_to_stream`); it ends with the station and leaves
    stop signals to it."""
    with stop_signals_blocked():
        pool = ProcessPoolExecutor(
            max_workers=1,
            mp_context=mp.get_context(start_method()),
            initializer=planning_worker_init,
            initargs=(os.getpid(),),
        )
        pool.submit(int)  # the worker process starts here, with the signals blocked
    return pool


def start_method() -> str:
    """fork on Linux from the main thread (see the module's docstring), else spawn."""
    forks = sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()
    return "fork" if forks and threading.current_thread() is threading.main_thread() else "spawn"


def planning_worker_init(parent_pid: int) -> None:
    """The planning worker's start: end with the station, and import what planning needs
    now, while the station meets its vehicle. It starts at the station's own priority
    (`yield_to_stream` lowers it for a session in real time)."""
    # it ignores SIGTERM (below), so the station's death is a SIGKILL to it: a worker only
    # computes, and has nothing to leave tidy
    end_with_parent(signal.SIGKILL)
    if os.getppid() != parent_pid:  # the station died before the request took hold
        os._exit(1)
    ignore_stop_signals()
    name_process(PLANNER_NAME)
    from . import leg_planner  # noqa: F401


def yield_to_stream(niceness: int) -> None:
    """In the planning worker, for a session in real time: planning bursts must not take
    the CPU from the stream, so the worker runs `niceness` below the station. Not in
    lockstep, where vehicle time stands still while a plan is computed: there the plan is
    what the whole session waits for, and a worker at nice 10 beside busy neighbours got a
    tenth of a core (park-yaw-failure beside three CPU hogs held 12.3 s of wall time for
    plans that take 0.75 s on a quiet machine)."""
    os.nice(niceness)
