"""An emulated SCAMP vehicle: firmware tick, UART, watchdog, props, SE(3) kinematics, faults.

`Emulator` is the whole vehicle as a state machine on vehicle time (no IO); `pty_server`
serves it on a pseudo-terminal in real (or scaled) time; `scamp-sim` is its CLI.
"""

from .emulator import Emulator, EmulatorConfig

__all__ = ["Emulator", "EmulatorConfig"]
