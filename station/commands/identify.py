"""`scamp-station identify`: measure the vehicle's props and calibration through the link
(station/identify) and write them as a vehicle profile."""

from __future__ import annotations

import argparse
import asyncio
import shlex
import sys
from pathlib import Path

from scamp_cli import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_PASSED,
    IN_PROCESS_VEHICLE,
    add_port_argument,
    output_file,
)
from scamp_cli.keys import add_key_arguments, signing_key

from ..runtime.lockstep import lockstep_loop_factory


def _sim_options(text: str) -> str:
    """--sim's string, which must split as a shell would split it."""
    try:
        shlex.split(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{text!r} does not split into options: {err}") from None
    return text


def add_arguments(ap: argparse.ArgumentParser) -> None:
    add_port_argument(ap, "identifies", IN_PROCESS_VEHICLE)
    add_key_arguments(ap, "identify in")
    ap.add_argument(
        "--out",
        type=lambda text: Path(output_file(text)),
        default=Path("vehicle.toml"),
        help="the vehicle profile to write (default vehicle.toml; its plot beside it, .png)",
    )
    ap.add_argument(
        "--sim",
        type=_sim_options,
        default="",
        metavar="ARGS",
        help="options for the embedded scamp-sim, as one string: --sim '--prop-profile "
        "props.toml --pendulum-tau 0'",
    )
    ap.add_argument(
        "--fly-back",
        action="store_true",
        help="put the vehicle back between experiments by flying it there on POSE, as on a "
        "vehicle without SIM_RESET (the default where the vehicle offers SIM_RESET: reset it)",
    )


def run(args: argparse.Namespace) -> int:
    # imported here: the fits need scipy.optimize (half a second), which no other
    # command of scamp-station should wait for
    from ..identify.identification import identify, write

    if args.port is not None and args.sim:
        print("scamp-station identify: --sim is for the embedded vehicle", file=sys.stderr)
        return EXIT_BAD_INPUT
    if not args.out.parent.is_dir():
        print(f"scamp-station identify: no folder {args.out.parent} for --out", file=sys.stderr)
        return EXIT_BAD_INPUT
    with asyncio.Runner(loop_factory=lockstep_loop_factory) as runner:
        result = runner.run(
            identify(args.port, shlex.split(args.sim), args.fly_back, signing_key(args))
        )
    for line in result.lines():
        print(line)
    try:
        written = write(result, args.out)
    except OSError as err:
        print(f"scamp-station identify: cannot write {args.out}: {err.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print("wrote " + ", ".join(str(p) for p in written))
    flagged = result.flagged()
    if flagged:  # said last, where a script reading the output looks
        print(
            f"identify: {'; '.join(flagged)} (see the points in {args.out}): the profile is "
            "written, and its calibration is in doubt"
        )
        return EXIT_FAILED
    return EXIT_PASSED
