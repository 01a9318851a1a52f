"""The emulated vehicle in the station's own process, in lockstep: bytes in, bytes out.

The same Emulator and Lockstep as `scamp-sim --lockstep` serves on a pty, without the pty
and the second process: what the station writes is handed to the vehicle at once (its
in-band bytes to the vehicle's port, its out-of-band frames to lockstep, which runs the
firmware loop up to each grant), and what the vehicle answers is there to read at once.
Every byte still passes through both codecs. `urlhandler/protocol_sim.py` makes it a
pyserial port, `sim://`, so that a station reaches it as it reaches any port.

Lockstep only: there is no wall clock here to run a real-time vehicle on (`scamp-sim` on a
pty is that vehicle). Until a station engages lockstep the vehicle runs a little after each
write, so that a station meeting it first (one on `--port`) is answered; engaging restarts
it at time 0, so a session is the same whichever way it met the vehicle.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable

from protocol.out_of_band import OutOfBandSplitter

from .emulator import Emulator, EmulatorConfig
from .lockstep import Lockstep
from .vehicle_files import VehicleFiles

FREE_RUN_S = 0.2  # vehicle seconds a vehicle not engaged runs after each write


class InProcessVehicle:
    """One vehicle that offers lockstep, driven by the bytes a station writes."""

    def __init__(self, reboot: Callable[[], Emulator]) -> None:
        self.emulator = reboot()
        self.lockstep = Lockstep(reboot)
        self.splitter = OutOfBandSplitter()
        self._out = bytearray()

    def write(self, data: bytes) -> None:
        """Bytes from the station: in-band ones reach the vehicle's port at the time the
        clock stands at; each out-of-band frame is lockstep's, and its answer (the bytes the
        vehicle sent up to the time reached, then SIM_CLOCK) is queued to be read."""
        lockstep = self.lockstep
        for piece in self.splitter.feed(data):
            if isinstance(piece, bytes):
                if lockstep.engaged:
                    self.emulator.receive(piece, lockstep.now_s)
                else:  # not engaged: the vehicle runs as far as it takes to answer
                    self._free_run(piece)
                continue
            self.emulator, answer = lockstep.handle(piece, self.emulator)
            self._out += answer

    def _free_run(self, data: bytes) -> None:
        """Before a station engages lockstep (one on `--port` meets its vehicle first) or
        after it lets go, the vehicle has no clock to run on: it runs FREE_RUN_S of vehicle
        time at once after each write, enough to answer a HELLO. Engaging restarts it."""
        emu = self.emulator
        emu.receive(data, emu.time_s)
        emu.run_until(emu.time_s + FREE_RUN_S)
        self._out += emu.take_output()

    def read(self, size: int) -> bytes:
        out = bytes(self._out[:size])
        del self._out[:size]
        return out

    @property
    def waiting(self) -> int:
        """Bytes there to read."""
        return len(self._out)

    def summary(self) -> dict[str, object]:
        """What `scamp-sim --summary-json` writes at its end, for this vehicle."""
        summary = self.emulator.summary()
        summary["tick_jitter_ms"] = {"p50": 0.0, "p99": 0.0, "max": 0.0, "n": 0}
        summary["bytes_unread"] = 0
        summary["lockstep"] = self.lockstep.stats.as_dict()
        return summary | {"late_ticks": []}


def write_summaries(files: VehicleFiles, vehicle: InProcessVehicle) -> None:
    """What scamp-sim writes at its end (the referee's summary to the log, the summary to
    --summary-json), then every file closed: the in-process vehicle's port is closing."""
    try:
        if files.log is not None:
            print(vehicle.emulator.referee.summary(), file=files.log)
        if files.summary_out is not None:
            with contextlib.suppress(OSError):
                json.dump(vehicle.summary(), files.summary_out, indent=2)
    finally:
        files.close()


def lockstep_only(config: EmulatorConfig) -> None:
    """The in-process vehicle is a lockstep one: a configuration asking otherwise is the
    operator's error, said in one line."""
    if not config.lockstep or not config.simulator:
        raise ValueError(
            "the emulator in the station's process runs in lockstep only: give it "
            "?arg=--lockstep, and no --no-sim-control (a real-time vehicle is scamp-sim on a pty)"
        )
