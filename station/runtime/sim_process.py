"""The station's embedded default vehicle: `scamp-sim` started as a process on a pty.

The station never imports the emulator; it runs it like any other program and talks to
the pty it announces, exactly as it would talk to a serial port.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

from protocol import LinkError

from .lifetime import end_with_parent


def embedded_vehicle_words(
    lockstep: bool,
    time_scale: int,
    seed: int,
    folder: Path,
    sim_args: Sequence[str] = (),
    key_words: Sequence[str] = (),
) -> list[str]:
    """The scamp-sim options of a session's embedded vehicle: its clock (lockstep, or real
    time at `time_scale`), its seed, the truth log and summary in the session's folder, then
    the session's own options and the signing key's."""
    clock = ["--lockstep"] if lockstep else ["--time-scale", str(time_scale)]
    return [
        *clock,
        "--seed",
        str(seed),
        "--truth-log",
        str(folder / "truth.jsonl"),
        "--summary-json",
        str(folder / "sim-summary.json"),
        *sim_args,
        *key_words,
    ]


def sim_command() -> list[str]:
    """scamp-sim of this station's own installation: the interpreter running the station,
    never whichever `scamp-sim` is first on PATH (a venv that is not activated, a pipx-style
    install, another checkout's broken one)."""
    return [sys.executable, "-m", "firmware_sim"]


class SimProcess:
    """Context manager: start scamp-sim with extra arguments, expose `.port`, stop it on exit."""

    def __init__(self, *args: str, startup_timeout: float = 20.0) -> None:
        self.args = list(args)
        self.startup_timeout = startup_timeout
        self.port = ""
        self.returncode: int | None = None
        self.stderr = ""
        self._proc: subprocess.Popen[str] | None = None

    def __enter__(self) -> SimProcess:
        try:
            self._proc = subprocess.Popen(
                [*sim_command(), *self.args],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                preexec_fn=end_with_parent,  # a killed station leaves no vehicle behind
                # out of the terminal's process group: Ctrl-C is the station's to handle,
                # and the station disarms the vehicle before it stops it
                start_new_session=True,
            )
        except OSError as err:
            raise LinkError(f"cannot start scamp-sim: {err}") from err
        assert self._proc.stdout is not None
        first = self._proc.stdout.readline()
        if not first.startswith("pty: "):
            self.__exit__(None, None, None)
            raise LinkError(f"scamp-sim did not start: {first.strip() or self.stderr.strip()}")
        self.port = first[5:].strip()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        proc = self._proc
        if proc is None:
            return
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        self.stderr = err or ""
        self.returncode = proc.returncode
        self._proc = None
