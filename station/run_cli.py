"""`scamp-station run SESSION.toml` and `scamp-station demo`."""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from pathlib import Path

from .session.config import SessionError, load
from .session.runner import SessionRunner

SESSIONS = Path(__file__).resolve().parent.parent / "sessions"
DEMO_SESSIONS = ("tank-experiment", "park", "park-yaw-failure", "large-maneuver")


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", help="a session file (TOML), or the name of a bundled one")
    p.add_argument(
        "--port",
        help="drive the vehicle on this port (pyserial URL); without it "
        "the station starts scamp-sim on a pty and drives that",
    )
    p.add_argument("--time-scale", type=int, help="time scale for the embedded scamp-sim")
    p.add_argument("--out", default="results", help="folder for session folders")


def resolve(name: str) -> Path:
    path = Path(name)
    if path.exists():
        return path
    bundled = SESSIONS / f"{name.removesuffix('.toml')}.toml"
    if bundled.exists():
        return bundled
    raise SessionError(
        f"{name}: no such session file (bundled ones: "
        f"{', '.join(sorted(f.stem for f in SESSIONS.glob('*.toml')))})"
    )


def run_one(path: Path, port: str | None, time_scale: int | None, out: str) -> bool:
    session = load(path)
    result = asyncio.run(SessionRunner(session, port, out, time_scale).run())
    for line in result.get("summary_lines", []):
        print(line)
    print(f"session folder: {result['folder']}")
    return bool(result.get("passed"))


def cmd_run(args: argparse.Namespace) -> int:
    try:
        return 0 if run_one(resolve(args.session), args.port, args.time_scale, args.out) else 1
    except SessionError as err:
        print(f"scamp-station run: {err}", file=sys.stderr)
        return 2


def cmd_demo(args: argparse.Namespace) -> int:
    started = time.monotonic()
    passed = []
    for name in DEMO_SESSIONS:
        print(f"=== {name} (time scale {args.time_scale}) ===", flush=True)
        passed.append(run_one(resolve(name), None, args.time_scale, args.out))
    print(
        f"demo: {sum(passed)} of {len(passed)} sessions passed in "
        f"{time.monotonic() - started:.0f} s; results in {Path(args.out).resolve()}"
    )
    return 0 if all(passed) else 1
