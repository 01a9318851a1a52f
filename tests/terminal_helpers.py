"""Reading what a program on a pty (its controlling terminal) writes, as a user's terminal
shows it."""

from __future__ import annotations

import os
import select
import time


def read_until(fd: int, needle: bytes, seen: bytearray, within_s: float = 60.0) -> None:
    deadline = time.monotonic() + within_s  # a bound on waiting, not a timing claim
    while needle not in seen:
        left = deadline - time.monotonic()
        assert left > 0, f"{needle!r} never came: {bytes(seen[-2000:])!r}"
        ready, _, _ = select.select([fd], [], [], left)
        if ready:
            try:
                seen += os.read(fd, 4096)
            except OSError:  # the station ended: EIO on the terminal
                return


def read_to_the_end(fd: int, seen: bytearray) -> None:
    while True:
        try:
            chunk = os.read(fd, 4096)
        except OSError:
            return
        if not chunk:
            return
        seen += chunk
