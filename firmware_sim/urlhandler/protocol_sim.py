"""`sim://`: the emulated vehicle in the caller's process, as a pyserial port.

    sim://?arg=--lockstep&arg=--seed&arg=7&arg=--truth-log&arg=/tmp/truth.jsonl

Each `arg` is one of scamp-sim's command-line words, in order: the vehicle is the one
`scamp-sim` would serve with them, in lockstep (`firmware_sim.in_process`). Like pyserial's
`loop://` it lives in the process; unlike it, it has a file descriptor (a pipe that is
readable while the vehicle has bytes to read), so an event loop selects on it as on a pty.
"""

from __future__ import annotations

import os
import urllib.parse
from typing import Any

import serial

from scamp_cli import ArgumentsError

from ..cli import build_parser, config_from_args
from ..in_process import InProcessVehicle, lockstep_only, write_summaries
from ..vehicle_files import VehicleFiles


def vehicle_args(url: str) -> list[str]:
    """scamp-sim's words from a sim:// URL."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "sim":
        raise serial.SerialException(f"{url!r} is not a sim:// URL")
    words = []
    for key, value in urllib.parse.parse_qsl(parts.query, keep_blank_values=True):
        if key != "arg":
            raise serial.SerialException(f"sim://: unknown option {key!r} (each word is arg=...)")
        words.append(value)
    return words


def sim_url(words: list[str]) -> str:
    """The sim:// URL of a vehicle scamp-sim would serve with `words`."""
    return "sim://?" + urllib.parse.urlencode([("arg", w) for w in words])


class Serial(serial.SerialBase):  # type: ignore[misc]  # pyserial has no types
    """The in-process vehicle behind pyserial's Serial interface."""

    is_open: bool  # pyserial's own (untyped) attribute

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._vehicle: InProcessVehicle | None = None
        self._files: VehicleFiles | None = None
        self._pipe: tuple[int, int] | None = None
        self._signalled = False
        super().__init__(*args, **kwargs)

    def open(self) -> None:
        if self._port is None:
            raise serial.SerialException("a port must be given before it is opened")
        if self.is_open:
            raise serial.SerialException("the port is open already")
        ap = build_parser()
        ap.raising = True
        try:
            args = ap.parse_args(vehicle_args(self.portstr))
            config = config_from_args(args)
            lockstep_only(config)
        except (ArgumentsError, ValueError) as err:
            raise serial.SerialException(f"sim://: {err}") from None
        try:
            self._files = VehicleFiles(config, args.truth_log, args.log, args.summary_json)
        except OSError as err:
            raise serial.SerialException(
                f"sim://: cannot open {err.filename}: {err.strerror}"
            ) from None
        self._vehicle = InProcessVehicle(self._files.new_vehicle)
        read_end, write_end = os.pipe()
        os.set_blocking(read_end, False)
        os.set_blocking(write_end, False)
        self._pipe = (read_end, write_end)
        self.is_open = True

    def close(self) -> None:
        if not self.is_open:
            return
        self.is_open = False
        if self._files is not None and self._vehicle is not None:
            write_summaries(self._files, self._vehicle)
        if self._pipe is not None:
            for fd in self._pipe:
                os.close(fd)
            self._pipe = None

    def _reconfigure_port(self, force_update: bool = False) -> None:
        pass  # no line settings: the vehicle paces its bytes at its own baud

    def fileno(self) -> int:
        if self._pipe is None:
            raise serial.PortNotOpenError()
        return self._pipe[0]

    @property
    def in_waiting(self) -> int:
        return self._vehicle.waiting if self._vehicle is not None else 0

    def read(self, size: int = 1) -> bytes:
        if self._vehicle is None or self._pipe is None:
            raise serial.PortNotOpenError()
        data = self._vehicle.read(size)
        if not self._vehicle.waiting and self._signalled:
            os.read(self._pipe[0], 1)
            self._signalled = False
        return data

    def write(self, data: Any) -> int:
        if self._vehicle is None or self._pipe is None:
            raise serial.PortNotOpenError()
        chunk = bytes(data)
        self._vehicle.write(chunk)
        if self._vehicle.waiting and not self._signalled:
            os.write(self._pipe[1], b"\0")  # readable until all is read
            self._signalled = True
        return len(chunk)

    def reset_input_buffer(self) -> None:
        pass  # nothing is there before the station asks

    def reset_output_buffer(self) -> None:
        pass

    def flush(self) -> None:
        pass
