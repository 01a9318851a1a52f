"""What the project says when a serial port cannot be opened: the OS's reason, once."""

from __future__ import annotations

import os


def open_error_reason(err: BaseException) -> str:
    """pyserial nests the OS's reason in its own words ("[Errno 2] could not open port X:
    [Errno 2] No such file or directory: 'X'"): the reason alone, as the OS words it."""
    errno = err.args[0] if err.args and isinstance(err.args[0], int) else None
    return os.strerror(errno) if errno is not None else str(err)
