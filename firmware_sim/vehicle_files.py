"""The files scamp-sim writes beside its vehicle (--truth-log, --log, --summary-json),
whether it serves the vehicle on a pty or a station runs it in its own process (`sim://`):
opened at once, so that a path that cannot be written is said before anything is served,
and closed quietly, as their disk may be full (what it could not take is lost, and was
said)."""

from __future__ import annotations

import contextlib
from types import TracebackType
from typing import TextIO

from .emulator import Emulator, EmulatorConfig


class VehicleFiles:
    """`log` is the violation log: the --log file, else `log_default` (scamp-sim's stderr;
    none in a station's process). Raises OSError where a file cannot be opened."""

    def __init__(
        self,
        config: EmulatorConfig,
        truth_log: str | None,
        log: str | None,
        summary_json: str | None,
        log_default: TextIO | None = None,
    ) -> None:
        self.config = config
        self._stack = contextlib.ExitStack()
        try:
            self.truth = self._open(truth_log)
            self.log = self._open(log) or log_default
            self.summary_out = self._open(summary_json)
        except OSError:
            self._stack.close()
            raise

    def _open(self, path: str | None) -> TextIO | None:
        if not path:
            return None
        f = open(path, "w")  # noqa: SIM115
        self._stack.callback(_quiet_close, f)
        return f

    def new_vehicle(self) -> Emulator:
        """The vehicle as at power-on; its truth log begins again with it."""
        if self.truth is not None:
            self.truth.seek(0)
            self.truth.truncate()
        emulator = Emulator(self.config, truth_log=self.truth)
        emulator.referee.sink = self.log
        return emulator

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> VehicleFiles:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _quiet_close(f: TextIO) -> None:
    with contextlib.suppress(OSError):
        f.close()
