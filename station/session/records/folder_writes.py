"""Whether the session folder can still be written. The first write that fails (a full
disk, a folder taken away) is kept here: the writer stops writing that file, and the
session stops with the props zeroed and the vehicle disarmed, saying which file and why,
since a session that cannot keep its record should not go on flying."""

from __future__ import annotations

import asyncio


class FolderWrites:
    def __init__(self) -> None:
        self.error: str | None = None
        self.failed = asyncio.Event()

    def fail(self, what: str, err: BaseException) -> None:
        """Writing `what` (a file of the folder) failed with `err`; the first one counts."""
        if self.error is None:
            reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
            self.error = f"cannot write {what}: {reason}"
            self.failed.set()
