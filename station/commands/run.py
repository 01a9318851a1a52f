"""`scamp-station run SESSION.toml` and `scamp-station demo`."""

from __future__ import annotations

import argparse
import asyncio
import importlib.util
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from scamp_cli import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INFEASIBLE,
    EXIT_INTERRUPTED,
    EXIT_LINK_FAILED,
    EXIT_PASSED,
    IN_PROCESS_VEHICLE,
    PTY_VEHICLE,
    add_port_argument,
    seed,
    stop_signal,
    time_scale,
    writable_folder,
)
from scamp_cli.keys import KeyFileError, SigningKey, add_key_arguments, key_words, signing_key

from ..runtime.lifetime import end_with_parent
from ..runtime.link import CLOCK_CHOICES
from ..runtime.lockstep import lockstep_loop_factory
from ..session.records.live_view import add_foxglove_argument
from ..session.runner import SessionRunner
from ..session.spec import overrides
from ..session.spec.bundled_files import resolve
from ..session.spec.config import SessionError, load
from ..session.spec.result import Ending

DEMO_SESSIONS = ("tank-experiment", "park", "park-yaw-failure", "large-maneuver")
# vehicle minutes each session lasts, about: the longest start first
DEMO_VEHICLE_MINUTES = {
    "park-yaw-failure": 1.8,
    "large-maneuver": 2.2,
    "tank-experiment": 0.8,
    "park": 0.6,
}


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", help="a session file (TOML), or the name of a bundled one")
    add_port_argument(
        p, "drives", f"{IN_PROCESS_VEHICLE}, or with --time-scale or --sim-pty {PTY_VEHICLE}"
    )
    add_key_arguments(p, "fly only")
    p.add_argument(
        "--clock",
        choices=CLOCK_CHOICES,
        default="auto",
        help="auto (default): lockstep wherever the vehicle offers it (the embedded "
        "scamp-sim does: the session runs on the vehicle's virtual clock, as fast as the CPU "
        "allows, the same on every run), else real time; lockstep: lockstep or nothing; "
        "real-time: paced real time whatever the vehicle offers",
    )
    p.add_argument(
        "--time-scale",
        type=time_scale,
        help="run the embedded scamp-sim in real time at this time scale (1..255), a "
        "rehearsal for hardware; without it (and without --clock real-time) it runs lockstep",
    )
    p.add_argument(
        "--sim-pty",
        action="store_true",
        help="fly the embedded vehicle as scamp-sim in its own process on a pty, in lockstep, "
        "the way a vehicle on a port is reached (by default, in lockstep, it is the emulator "
        "in the station's process: the same truth log, faster)",
    )
    p.add_argument(
        "--seed",
        type=seed,
        help="seed of every random draw of the embedded vehicle (default: the session's "
        "[sim] seed, else 0)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change one key of the session file, as its errors name it (sim.ber=1e-4, "
        "maneuver[1].tf=20, fault[1].prop=3; the first [[maneuver]] is maneuver[1]); the "
        "value as in TOML; repeat for more",
    )
    p.add_argument("--out", default="results", help="folder for session folders")
    add_foxglove_argument(p)


#: how a session ended -> the exit status
EXIT_OF_ENDING: dict[Ending, int] = {
    Ending.PASSED: EXIT_PASSED,
    Ending.FAILED: EXIT_FAILED,
    Ending.STOPPED: EXIT_FAILED,
    Ending.NOT_STARTED: EXIT_BAD_INPUT,
    Ending.LINK_FAILED: EXIT_LINK_FAILED,
    Ending.FOLDER_FAILED: EXIT_BAD_INPUT,  # the results folder stopped taking the record
    Ending.INTERRUPTED: EXIT_INTERRUPTED,
    Ending.INFEASIBLE: EXIT_INFEASIBLE,
}


def _writable(out: str) -> None:
    try:
        writable_folder(out)
    except argparse.ArgumentTypeError as err:
        raise SessionError(str(err)) from None


def _signing_key(args: argparse.Namespace) -> SigningKey | None:
    try:
        return signing_key(args)
    except KeyFileError as err:
        raise SessionError(str(err)) from None


def run_one(args: argparse.Namespace) -> int:
    try:
        changes = [overrides.parse(text) for text in args.set]
    except overrides.OverrideError as err:
        raise SessionError(str(err)) from None
    _writable(args.out)
    session = load(resolve(args.session), changes)
    if args.port is not None and args.time_scale is not None:
        raise SessionError("--time-scale is for the embedded vehicle: one on --port keeps its own")
    if args.time_scale is not None and args.clock == "lockstep":
        raise SessionError("--time-scale runs in real time: it does not go with --clock lockstep")
    if args.port is not None and args.seed is not None:
        raise SessionError("--seed is for the embedded vehicle: one on --port has its own")
    if args.port is not None and args.sim_pty:
        raise SessionError("--sim-pty is for the embedded vehicle: one on --port is where it is")
    runner = SessionRunner(
        session,
        args.port,
        args.out,
        args.time_scale,
        clock=args.clock,
        seed=args.seed,
        foxglove_port=args.foxglove,
        foxglove_host=args.foxglove_host,
        sim_pty=args.sim_pty,
        key=_signing_key(args),
    )
    try:
        with asyncio.Runner(loop_factory=lockstep_loop_factory) as loop_runner:
            result = loop_runner.run(runner.run())
    except KeyboardInterrupt:  # the session zeroed the props and wrote its folder first
        if runner.folder.exists():  # (none if it was stopped before it met its vehicle)
            print(f"session folder: {runner.folder}", flush=True)
        raise
    for line in result.summary_lines:
        print(line)
    print(f"session folder: {result.folder}")
    return EXIT_OF_ENDING[result.ended]


def cmd_run(args: argparse.Namespace) -> int:
    try:
        return run_one(args)
    except SessionError as err:
        print(f"scamp-station run: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT


def cmd_demo(args: argparse.Namespace) -> int:
    """The bundled sessions, `--jobs` at a time, each `scamp-station run` in its own process
    with its own scamp-sim; their lines are printed as they come (each names its session)."""
    try:
        _writable(args.out)
    except SessionError as err:
        print(f"scamp-station demo: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    started = time.monotonic()
    # the longest first, so that the lanes finish together
    order = sorted(DEMO_SESSIONS, key=lambda name: -DEMO_VEHICLE_MINUTES.get(name, 0.0))
    lock = threading.Lock()
    results: dict[str, int] = {}
    running: list[subprocess.Popen[str]] = []
    stopping = threading.Event()

    clock = "lockstep" if args.time_scale is None else f"real time x{args.time_scale}"

    def run_session(name: str) -> None:
        with lock:
            if stopping.is_set():
                return
            print(f"=== {name} ({clock}) ===", flush=True)
        cmd = [sys.executable, "-m", "station", "run", name, "--out", args.out, *key_words(args)]
        if args.time_scale is not None:
            cmd += ["--time-scale", str(args.time_scale)]
        with subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            preexec_fn=end_with_parent,  # a killed demo leaves no session running
        ) as proc:
            with lock:
                running.append(proc)
            assert proc.stdout is not None
            for line in proc.stdout:
                with lock:
                    print(line if line.startswith("[") else f"[{name}] {line}", end="", flush=True)
        results[name] = proc.returncode

    pool = ThreadPoolExecutor(max_workers=args.jobs)
    try:
        list(pool.map(run_session, order))
    except KeyboardInterrupt:
        # Ctrl-C, SIGTERM or SIGHUP to the demo alone: each session running is stopped the
        # same way (it zeroes its props, disarms its vehicle and writes its folder), and
        # none is started after
        with lock:
            stopping.set()
            for proc in running:
                if proc.poll() is None:
                    proc.send_signal(stop_signal())
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    passed = [name for name in DEMO_SESSIONS if results.get(name) == 0]
    for name in DEMO_SESSIONS:
        print(f"{'PASS' if name in passed else 'FAIL'} {name}")
    out = Path(args.out).resolve()
    print(
        f"demo: {len(passed)} of {len(DEMO_SESSIONS)} sessions passed in "
        f"{time.monotonic() - started:.0f} s, {args.jobs} at a time; results in {out}"
    )
    print(where_to_look())
    return 0 if len(passed) == len(DEMO_SESSIONS) else 1


def where_to_look() -> str:
    """The demo's last line: what each session folder holds to look at. Its pictures only
    where matplotlib is installed (a plain `pip install .` has none)."""
    live = (
        "open its session.mcap in Foxglove (docs/foxglove.md), or watch a session live with "
        "`scamp-station run NAME --foxglove`"
    )
    if importlib.util.find_spec("matplotlib") is None:
        return (
            "where to look: each session folder has summary.txt and telemetry.csv (no "
            "pictures: matplotlib is not installed, pip install '.[plot]'); `scamp-station "
            f"show FOLDER` prints its summary again; {live}"
        )
    return (
        "where to look: each session folder has session.png (the flight against time) and "
        "path.png (its path); `scamp-station show FOLDER` prints its summary again and "
        f"redraws them; {live}"
    )
