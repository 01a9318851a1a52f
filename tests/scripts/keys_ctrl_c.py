"""Ctrl-C pressed on the pilot's screen (Textual's test pilot at the keys), in a process of
its own: the station stops as Ctrl-C stops it everywhere. Run by test_pilot_devices.py."""

from __future__ import annotations

import asyncio
import sys

from scamp_cli import exit_status_of
from station.hand.keys_app import fly_with_test_pilot
from station.hand.session import HandSession, PilotOptions


async def drive(pilot) -> None:  # type: ignore[no-untyped-def]
    await pilot.press("w", "l")
    await asyncio.sleep(0.5)
    await pilot.press("ctrl+c")


def main() -> int:
    session = HandSession(PilotOptions(out=sys.argv[1], clock="real-time", time_scale=2))
    flight = asyncio.run(fly_with_test_pilot(session, drive))
    if isinstance(flight.error, asyncio.CancelledError):
        raise KeyboardInterrupt
    return 0


if __name__ == "__main__":
    sys.exit(exit_status_of("keys_ctrl_c", main))
