"""Child processes that end with the station: the embedded scamp-sim and the planning
worker. On Linux the kernel signals a child when its parent dies, even by SIGKILL
(prctl PR_SET_PDEATHSIG), so a killed station leaves no vehicle or planner running;
elsewhere a child outlives a killed parent, as before."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys

PR_SET_PDEATHSIG = 1

# loaded here, in the parent: a forked child about to exec should only make the call
_LIBC = (
    ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    if sys.platform.startswith("linux")
    else None
)


def end_with_parent(sig: int = signal.SIGTERM) -> None:
    """Ask for `sig` when the parent process dies (Linux; a no-op elsewhere)."""
    if _LIBC is not None:
        _LIBC.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)


def planning_worker_init(parent_pid: int, niceness: int) -> None:
    """The planning worker's start: end with the station, yield the CPU to its stream, and
    import what planning needs now, while the station meets its vehicle."""
    end_with_parent()
    if os.getppid() != parent_pid:  # the station died before the request took hold
        os._exit(1)
    os.nice(niceness)
    # Ctrl-C at a terminal reaches the whole process group: it is the station's to handle
    # (it shuts the worker down), not a traceback of the worker's own
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from .session import leg_planner  # noqa: F401
