"""Stopping a process as a loaded machine stalls it, for tests that need it stopped *now*."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path


def _all_stopped(pid: int) -> bool:
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
        # the state follows the command name, which is in parentheses and may hold spaces
        states = [(t / "stat").read_text().rsplit(")", 1)[1].split()[0] for t in tasks]
    except (FileNotFoundError, ProcessLookupError):
        return True  # gone: it runs no more either
    return all(s in ("T", "t") for s in states)


def stop(pid: int, within_s: float = 5.0) -> None:
    """SIGSTOP, and return only once every thread of `pid` has stopped: the signal is
    delivered when the kernel gets to it, which on a loaded machine is not at once."""
    os.kill(pid, signal.SIGSTOP)
    deadline = time.monotonic() + within_s
    while not _all_stopped(pid):
        if time.monotonic() > deadline:
            raise AssertionError(f"process {pid} did not stop within {within_s} s")
        time.sleep(0.0005)


def resume(pid: int) -> None:
    os.kill(pid, signal.SIGCONT)


def children(pid: int) -> list[int]:
    """The processes `pid` started, from any of its threads (a child started by a thread is
    listed under that thread's own task)."""
    found: list[int] = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            found += [int(c) for c in (task / "children").read_text().split()]
    except (FileNotFoundError, ProcessLookupError):
        pass
    return found
