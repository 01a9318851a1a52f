"""Child processes that end with the station (the embedded scamp-sim, the planning worker),
and the stop signals every console script ends on. On Linux the kernel signals a child when
its parent dies, even by SIGKILL (prctl PR_SET_PDEATHSIG), so a killed station leaves no
vehicle or planner running; elsewhere a child outlives a killed parent."""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import signal
import sys
import threading
from collections.abc import Iterator

import scamp_cli

PR_SET_NAME = 15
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


def name_process(name: str) -> None:
    """The name `ps` and /proc/PID/comm show for this process (Linux, at most 15 bytes; a
    no-op elsewhere): a forked worker otherwise shows the station's own command line."""
    if _LIBC is not None:
        _LIBC.prctl(PR_SET_NAME, ctypes.c_char_p(name.encode()[:15]), 0, 0, 0)


STOP_SIGNALS = tuple(scamp_cli.STOP_SIGNALS)  # the signals every console script stops on


@contextlib.contextmanager
def stop_signals_blocked() -> Iterator[None]:
    """Start worker processes in here: a child starts with these signals blocked (the mask
    is inherited across fork and exec), so a SIGTERM or SIGHUP to the process group while it
    starts cannot kill it before it ignores them. The station gets its own on leaving.
    multiprocessing's resource tracker, started with the first pool, only ever unblocks
    SIGINT and SIGTERM: SIGHUP stays blocked there, where it killed it (and the station's
    pool then spoke to a new tracker that knew none of its semaphores: a traceback each)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def ignore_stop_signals() -> None:
    """In a worker process of the station's: Ctrl-C at a terminal, and SIGTERM or SIGHUP
    sent to the process group (systemd, a batch scheduler, a closed terminal), reach every
    process of the group. They are the station's to handle (it ends the session, disarms the
    vehicle and shuts its workers down), not a traceback or a sudden death of the worker's."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)  # see stop_signals_blocked
