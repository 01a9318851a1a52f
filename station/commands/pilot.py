"""`scamp-station pilot`: fly the vehicle by hand, with two sticks (docs/pilot.md)."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

import protocol as p
from scamp_cli import (
    EXIT_BAD_INPUT,
    IN_PROCESS_VEHICLE,
    PTY_VEHICLE,
    add_port_argument,
    positive_float,
    seed,
    time_scale,
    writable_folder,
)
from scamp_cli.keys import KeyFileError, add_key_arguments, signing_key

from ..hand.faults import FaultSpecError, parse_fault
from ..hand.flight import DEFAULT_PERIOD_S
from ..hand.scripted import ScriptedInput, ScriptError, read_script
from ..hand.session import HandSession, InputSource, PilotError, PilotOptions, PilotResult
from ..planning.prop_specs import VehicleProfile, VehicleProfileError
from ..runtime.lockstep import lockstep_loop_factory
from ..session.records.live_view import add_foxglove_argument


def _fault(text: str) -> object:
    try:
        return parse_fault(text)
    except FaultSpecError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("--fault ")) from None


def add_arguments(ap: argparse.ArgumentParser) -> None:
    add_port_argument(
        ap, "starts", f"{PTY_VEHICLE}, to be flown by hand (with --script, {IN_PROCESS_VEHICLE})"
    )
    device = ap.add_mutually_exclusive_group()
    device.add_argument(
        "--keys", action="store_true", help="the keyboard, on a terminal screen (the default)"
    )
    device.add_argument("--gamepad", action="store_true", help="a gamepad, through SDL")
    device.add_argument(
        "--script",
        metavar="FILE",
        help="a file of timed stick states, flown as a pilot would (docs/pilot.md); the "
        "embedded vehicle then runs lockstep, as fast as the CPU allows",
    )
    ap.add_argument(
        "--gamepad-map", metavar="FILE", help="which stick does what (default: the bundled map)"
    )
    ap.add_argument(
        "--gamepad-map-show",
        action="store_true",
        help="print the bundled gamepad map, to copy and edit, and exit",
    )
    ap.add_argument(
        "--fault",
        type=_fault,
        action="append",
        default=[],
        metavar="PROPS:KIND[@T]",
        help="inject a fault on a simulator T vehicle seconds after arming (at once without "
        "@T), to rehearse with: 5,6:DEAD@10, 3:STUCK=20, 1:WEAK=50@5; repeat for more",
    )
    ap.add_argument(
        "--time-scale",
        type=time_scale,
        default=None,
        help="the embedded vehicle's clock speed-up in real time (default 1: real time)",
    )
    ap.add_argument(
        "--seed", type=seed, default=0, help="seed of the embedded vehicle's random draws"
    )
    ap.add_argument(
        "--cycle",
        type=positive_float,
        default=DEFAULT_PERIOD_S,
        metavar="SECONDS",
        help=f"one bracket cycle of the assist (default {DEFAULT_PERIOD_S:g} s): longer "
        "cycles fly a lost direction faster, with larger swings of the axes they borrow",
    )
    ap.add_argument(
        "--vehicle",
        metavar="FILE",
        help="each prop as measured (the vehicle.toml `scamp-station identify` writes): its "
        "curve inverted in the mix, its calibration and lag used (default: the spec's ideal "
        "props and the vehicle's HELLO_ACK calibration)",
    )
    ap.add_argument(
        "--prop-profile",
        metavar="FILE",
        help="the embedded vehicle's props (scamp-sim --prop-profile)",
    )
    ap.add_argument(
        "--body",
        metavar="NAME|FILE",
        help="the embedded vehicle as a body in water (scamp-sim --body)",
    )
    add_key_arguments(ap, "fly only")
    ap.add_argument("--out", default="results", help="folder for the session folder")
    add_foxglove_argument(ap)


def _options(args: argparse.Namespace) -> PilotOptions:
    if args.port is not None and args.time_scale is not None:
        raise PilotError("--time-scale is for the embedded vehicle: one on --port keeps its own")
    if args.port is not None and args.body is not None:
        raise PilotError("--body is for the embedded vehicle: one on --port is what it is")
    try:
        writable_folder(args.out)
    except argparse.ArgumentTypeError as err:
        raise PilotError(str(err)) from None
    try:
        key = signing_key(args)
    except KeyFileError as err:
        raise PilotError(str(err)) from None
    if args.port is not None and args.prop_profile is not None:
        raise PilotError("--prop-profile is for the embedded vehicle: one on --port has its own")
    profile = None
    if args.vehicle is not None:
        try:
            profile = VehicleProfile.load(Path(args.vehicle))
        except (OSError, VehicleProfileError) as err:
            raise PilotError(
                f"--vehicle {args.vehicle}: {getattr(err, 'strerror', None) or err}"
            ) from None
    sim_args: list[str] = []
    if args.body:
        sim_args += ["--body", args.body]
    if args.prop_profile:
        if not Path(args.prop_profile).is_file():
            raise PilotError(f"--prop-profile {args.prop_profile}: no such file")
        sim_args += ["--prop-profile", str(Path(args.prop_profile).resolve())]
    scripted = args.script is not None
    if scripted and args.time_scale is not None:
        raise PilotError("--time-scale is for a person at the sticks: a --script runs lockstep")
    return PilotOptions(
        port=args.port,
        out=args.out,
        # a script runs on the vehicle's clock: lockstep where the vehicle offers it (the
        # embedded one does, in this process); a person at the sticks, in real time
        clock=("lockstep" if args.port is None else "auto") if scripted else "real-time",
        time_scale=args.time_scale or 1,
        seed=args.seed,
        key=key,
        faults=tuple(args.fault),
        foxglove_port=args.foxglove,
        foxglove_host=args.foxglove_host,
        period_s=args.cycle,
        lag_s=profile.max_lag_s if profile is not None else PilotOptions.lag_s,
        profile=profile,
        sim_args=tuple(sim_args),
    )


def _source(args: argparse.Namespace) -> InputSource | None:
    """The input device's adapter; None for the keys, whose screen runs the session on a
    thread of its own (keys_app)."""
    if args.script is not None:
        try:
            return ScriptedInput(read_script(args.script))
        except ScriptError as err:
            raise PilotError(str(err)) from None
    if args.gamepad:
        from ..hand.gamepad import GamepadError, GamepadInput, open_pad, read_map

        try:
            mapping = read_map(args.gamepad_map)
            return GamepadInput(open_pad(), mapping)
        except GamepadError as err:
            raise PilotError(str(err)) from None
    if not sys.stdin.isatty() or not sys.stdout.isatty():
        raise PilotError("--keys needs a terminal (for a file of stick states: --script FILE)")
    return None


def _fly(session: HandSession, source: InputSource | None) -> PilotResult:
    """The session to its end: on this thread's loop, or under the keys' screen. Raises
    PilotError and p.LinkError (nothing started), KeyboardInterrupt (stopped by a signal,
    the vehicle disarmed and the folder written)."""
    if source is not None:
        with asyncio.Runner(loop_factory=lockstep_loop_factory) as runner:
            return runner.run(session.run(source))
    from ..hand.keys_app import fly_with_keys

    flight = fly_with_keys(session)
    for line in session.events:  # what the screen showed, kept on the terminal
        print(line)
    if isinstance(flight.error, asyncio.CancelledError):
        raise KeyboardInterrupt
    if flight.error is not None:
        raise flight.error
    assert flight.result is not None
    return flight.result


def run(args: argparse.Namespace) -> int:
    if args.gamepad_map_show:
        from ..hand.gamepad import default_map_text

        sys.stdout.write(default_map_text())
        return 0
    try:
        options = _options(args)
        source = _source(args)
    except PilotError as err:
        print(f"scamp-station pilot: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    session = HandSession(
        options, say=None if source is None else lambda line: print(line, flush=True)
    )
    try:
        result = _fly(session, source)
    except (PilotError, p.LinkError) as err:
        print(f"scamp-station pilot: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        if session.folder.exists():
            print(f"session folder: {session.folder}", flush=True)
        raise
    for line in result.lines:
        print(line)
    print(f"session folder: {result.folder}")
    return result.exit_status
