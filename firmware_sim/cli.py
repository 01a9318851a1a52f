"""scamp-sim: an emulated SCAMP vehicle on a pseudo-terminal."""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import ExitStack
from pathlib import Path

from protocol.vehicle import DEFAULT_BAUD, DEFAULT_TICK_HZ, DEFAULT_WATCHDOG_MS
from scamp_cli import (
    OneLineParser,
    exit_status_of,
    new_path,
    number,
    output_file,
    seed,
    text_file,
)
from scamp_cli.keys import add_key_arguments, read_key

from .body import BodyError, BodyModel, bundled_bodies
from .emulator import EmulatorConfig
from .prop_profile import ProfileError, PropProfile
from .pty_server import PtyServer, announce
from .vehicle_files import VehicleFiles


def build_parser() -> OneLineParser:
    d = EmulatorConfig()
    ap = OneLineParser(
        version=True,
        prog="scamp-sim",
        description="Emulated SCAMP vehicle: opens a pty, prints 'pty: PATH' and serves the "
        "SCAMP link protocol until SIGINT/SIGTERM.",
    )
    ap.add_argument(
        "--time-scale",
        type=int,
        default=1,
        metavar="K",
        help="vehicle clock runs K times real time (1..255; in HELLO_ACK)",
    )
    ap.add_argument(
        "--baud",
        type=int,
        default=DEFAULT_BAUD,
        help="line rate; bytes are paced at baud/10 per second of vehicle time",
    )
    ap.add_argument("--tick-hz", type=int, default=DEFAULT_TICK_HZ, help="firmware tick rate")
    ap.add_argument(
        "--watchdog-ms", type=int, default=DEFAULT_WATCHDOG_MS, help="watchdog timeout while armed"
    )
    ap.add_argument(
        "--lag",
        type=float,
        default=d.lag_s,
        metavar="SECONDS",
        help="prop first-order time constant (0: none)",
    )
    ap.add_argument(
        "--delay",
        type=float,
        default=d.delay_s,
        metavar="SECONDS",
        help="prop transport delay, rounded to whole ticks (0: none)",
    )
    ap.add_argument(
        "--prop-profile",
        metavar="FILE",
        type=text_file,
        help="each prop's own delay, lag and gain forward and reverse, deadband and "
        "saturating curve (TOML; docs/emulator.md); --lag and --delay are its defaults",
    )
    ap.add_argument(
        "--prop",
        action="append",
        default=[],
        metavar="N:KEY=VALUE",
        help="one prop's one key, over the profile (3:gain_reverse=0.7, 1:deadband=4); "
        "repeat for more",
    )
    ap.add_argument(
        "--pendulum-tau",
        type=float,
        default=d.pendulum_tau_s,
        metavar="SECONDS",
        help="time constant of the pendulum righting roll and pitch (0: off)",
    )
    ap.add_argument(
        "--body",
        metavar="NAME|FILE",
        help="the vehicle as a body in water: rigid-body dynamics, added mass, drag, the "
        "pendulum and each prop's thrust (TOML; docs/emulator.md), instead of the paper's "
        f"kinematics; bundled: {', '.join(bundled_bodies())}",
    )
    ap.add_argument(
        "--body-change",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="one coefficient of the --body changed: added_mass=F, drag=F (linear and "
        "quadratic), pendulum=F (its arm) as factors on the file's, misalign_deg.N=DEG (prop "
        "N's thrust line tilted); the thrust stays the file's; repeat for more",
    )
    add_key_arguments(ap, "take")
    ap.add_argument(
        "--require-signed",
        action="store_true",
        help="take signed sessions only: a plain HELLO is answered DENIED, no unsigned frame "
        "is taken, and no lockstep is offered (needs --key)",
    )
    ap.add_argument(
        "--pose-noise-mm",
        type=float,
        default=d.pose_noise_mm,
        metavar="MM",
        help="tracking noise in POSE: standard deviation of each position axis (0: exact)",
    )
    ap.add_argument(
        "--pose-noise-deg",
        type=float,
        default=d.pose_noise_deg,
        metavar="DEG",
        help="tracking noise in POSE: standard deviation of each attitude axis (0: exact)",
    )
    ap.add_argument("--ber", type=float, default=0.0, help="bit error rate, both directions")
    ap.add_argument(
        "--drop", type=float, default=0.0, help="probability that a byte is lost, both directions"
    )
    ap.add_argument("--seed", type=seed, default=0, help="seed of every random source")
    ap.add_argument(
        "--truth-log",
        metavar="FILE",
        type=output_file,
        help="write ground truth (pose, prop speeds, faults) every tick, JSON lines",
    )
    ap.add_argument(
        "--summary-json",
        metavar="FILE",
        type=output_file,
        help="write the exit summary (counters, violations, tick jitter, late ticks) as JSON",
    )
    ap.add_argument(
        "--log", metavar="FILE", type=output_file, help="violation log (default: stderr)"
    )
    ap.add_argument(
        "--link", metavar="PATH", type=new_path, help="also make PATH a symlink to the pty"
    )
    ap.add_argument(
        "--no-sim-control",
        action="store_true",
        help="behave like the real firmware: HELLO_ACK simulator flag clear, SIM_* answered DENIED",
    )
    ap.add_argument(
        "--lockstep",
        action="store_true",
        help="offer lockstep (HELLO_ACK flag bit 1): once a station engages it, the vehicle "
        "restarts at time 0 and its clock stands still until the station grants it time "
        "(docs/protocol.md); until then it runs in real time like any vehicle",
    )
    ap.add_argument(
        "--spin-ms",
        type=number(0, 1000),
        default=None,
        help="poll instead of sleeping for the last MS of wall time before each tick: a "
        "sleeping process can wake tens of ms late. Default: the whole tick at time scale 1 "
        "or below while armed, as the firmware's own loop runs (tick within a fraction of a "
        "ms, for one core); above it, and disarmed, 6 ms, at most 30%% of the wall-clock "
        "tick, leaving the CPU to the station. 0: always sleep",
    )
    ap.add_argument(
        "--strict", action="store_true", help="exit 1 if the station committed any spec violation"
    )
    return ap


def prop_profile_from_args(args: argparse.Namespace) -> PropProfile | None:
    """--prop-profile and --prop over --lag and --delay; None when neither is given (every
    prop ideal, as the emulator always was)."""
    if args.prop_profile is None and not args.prop:
        return None
    uniform = PropProfile.uniform(args.lag, args.delay)
    profile = (
        PropProfile.load(Path(args.prop_profile), uniform.props[0])
        if args.prop_profile is not None
        else uniform
    )
    for change in args.prop:
        prop, sep, rest = change.partition(":")
        key, eq, value = rest.partition("=")
        try:
            number = int(prop), float(value)
        except ValueError:
            number = None
        if not (sep and eq) or number is None:
            raise ProfileError(f"--prop {change}: must be N:KEY=VALUE, as 3:gain_reverse=0.7")
        profile = profile.with_changes(number[0], key, number[1])
    return profile


def body_from_args(args: argparse.Namespace) -> BodyModel | None:
    """--body, with each --body-change over it in order."""
    if args.body is None:
        if args.body_change:
            raise BodyError("--body-change changes a --body: give --body NAME|FILE too")
        return None
    body = BodyModel.load(args.body)
    for change in args.body_change:
        key, eq, value = change.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not eq or number is None:
            raise BodyError(f"--body-change {change}: must be KEY=VALUE, as drag=0.5")
        body = body.changed(key, number)
    return body


def config_from_args(args: argparse.Namespace) -> EmulatorConfig:
    return EmulatorConfig(
        props=prop_profile_from_args(args),
        body=body_from_args(args),
        key=read_key(args.key) if args.key is not None else None,
        key_id=args.key_id,
        require_signed=args.require_signed,
        tick_hz=args.tick_hz,
        baud=args.baud,
        time_scale=args.time_scale,
        watchdog_ms=args.watchdog_ms,
        lag_s=args.lag,
        delay_s=args.delay,
        pendulum_tau_s=args.pendulum_tau,
        pose_noise_mm=args.pose_noise_mm,
        pose_noise_deg=args.pose_noise_deg,
        ber=args.ber,
        drop=args.drop,
        seed=args.seed,
        simulator=not args.no_sim_control,
        lockstep=args.lockstep,
    )


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.require_signed and args.key is None:
        ap.error("--require-signed needs --key FILE")
    if args.require_signed and args.lockstep:
        ap.error(
            "--lockstep with --require-signed: a vehicle that requires signing offers no "
            "lockstep (out-of-band frames are never signed)"
        )
    try:
        config = config_from_args(args)
    except ValueError as err:
        ap.error(str(err))
    return exit_status_of("scamp-sim", lambda: _serve(args, config))


def _serve(args: argparse.Namespace, config: EmulatorConfig) -> int:
    """Serve until SIGINT or SIGTERM (its usual end: 0), then write the summaries."""
    with ExitStack() as stack:
        try:
            files = stack.enter_context(
                VehicleFiles(config, args.truth_log, args.log, args.summary_json, sys.stderr)
            )
        except OSError as err:
            print(f"scamp-sim: cannot open {err.filename}: {err.strerror}", file=sys.stderr)
            return 2
        log, summary_out = files.log or sys.stderr, files.summary_out
        server = PtyServer(
            files.new_vehicle(),
            link_path=args.link,
            spin_s=None if args.spin_ms is None else max(0.0, args.spin_ms) / 1000,
            reboot=files.new_vehicle,
        )
        stack.callback(server.close)
        server.install_signal_handlers()
        print(f"scamp-sim: seed {config.seed}, time scale {config.time_scale}", file=log)
        announce(server.path)
        server.serve()
        emulator = server.emulator
        summary = emulator.summary()
        # the firmware loop's lateness against real-time deadlines: none in lockstep
        summary["tick_jitter_ms"] = server.jitter.percentiles_ms()
        summary["bytes_unread"] = server.bytes_unread
        if server.lockstep is not None:
            summary["lockstep"] = server.lockstep.stats.as_dict()
        print(emulator.referee.summary(), file=log)
        print("scamp-sim: " + json.dumps(summary), file=log)
        log.flush()
        if summary_out is not None:  # with each late tick's time (too long for the log's line)
            try:
                late = {"late_ticks": server.jitter.late_ticks_json()}
                json.dump(summary | late, summary_out, indent=2)
                summary_out.flush()
            except OSError as err:
                print(f"scamp-sim: cannot write {args.summary_json}: {err.strerror}", file=log)
                return 2
        if args.strict and emulator.referee.strict_failures:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
