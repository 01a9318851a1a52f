"""`scamp-station watch`: what a vehicle says, without commanding it. A status console, as
MAVProxy's is for a MAVLink vehicle: the HELLO_ACK, then a line of STATUS and POSE every
so often, then the link's counters. It never arms the vehicle nor sends a prop command;
SET_RATE only where asked (--status-ms, --pose-ms), and it stays as set."""

from __future__ import annotations

import argparse
import asyncio
import math
import sys

import protocol as p
from protocol.vehicle import DEFAULT_BAUD
from scamp_cli import (
    EXIT_BAD_INPUT,
    add_port_argument,
    positive_float,
    positive_int,
    time_scale,
    whole_number,
)
from scamp_cli.keys import add_key_arguments, key_words, signing_key

from ..runtime.link import VehicleLink
from ..runtime.sim_process import SimProcess
from ..session.records.foxglove_record import FoxgloveRecord
from ..session.records.live_view import LiveView, add_foxglove_argument
from ..session.records.view import health_text, props_text
from ..session.spec.config import SessionError

PERIOD_MS = whole_number(0, 65535)  # SET_RATE's period, a u16


def add_arguments(ap: argparse.ArgumentParser) -> None:
    add_port_argument(ap, "watches")
    ap.add_argument(
        "--baud",
        type=positive_int,
        default=DEFAULT_BAUD,
        help=f"line rate (default {DEFAULT_BAUD})",
    )
    ap.add_argument(
        "--seconds",
        type=positive_float,
        default=None,
        help="vehicle seconds to watch (default: until Ctrl-C)",
    )
    ap.add_argument(
        "--every",
        type=positive_float,
        default=1.0,
        help="vehicle seconds between lines (default 1)",
    )
    ap.add_argument("--status-ms", type=PERIOD_MS, help="ask for STATUS every MS (0 turns it off)")
    ap.add_argument("--pose-ms", type=PERIOD_MS, help="ask for POSE every MS (0 turns it off)")
    ap.add_argument(
        "--time-scale", type=time_scale, default=1, help="for the embedded scamp-sim (default 1)"
    )
    add_foxglove_argument(ap)
    add_key_arguments(ap, "watch in")


def vehicle_line(info: p.HelloAck, port: str) -> str:
    kind = "a simulator" if info.simulator else "firmware"
    return (
        f"vehicle {info.firmware_id!r} on {port} ({kind}): protocol {info.protocol_version}, "
        f"{info.n_props} props, tick {info.tick_hz} Hz, watchdog {info.watchdog_ms} ms, "
        f"{info.rot_units_per_rad_s} units per rad/s, {info.trans_units_per_m_s} per m/s, "
        f"time scale {info.time_scale}"
    )


def status_line(status: p.Status | None, pose: p.Pose | None, link: dict[str, object]) -> str:
    """One line: the vehicle's time, mode, prop speeds and health; the pose; the link."""
    parts = []
    if status is None:
        parts.append("no new STATUS")
    else:
        speeds = props_text(status.prop_speeds)
        flags = " WATCHDOG TRIPPED" if status.flags & p.STATUS_FLAG_WATCHDOG_TRIPPED else ""
        parts.append(
            f"t={status.time_ms / 1000:9.2f} s {status.mode.name}{flags}  props {speeds}  "
            f"health {health_text(status.prop_ok)}"
        )
    if pose is not None:
        x, y, z = pose.position_m
        w, qx, qy, qz = pose.attitude
        yaw = math.degrees(math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)))
        parts.append(f"pose {x:+.4f} {y:+.4f} {z:+.4f} m, yaw {yaw:+7.2f} deg")
    parts.append(
        f"rx {link['frames_received']} lost {link['lost']} crc {link['crc_errors']} "
        f"undecodable {link['undecodable']}"
    )
    return " | ".join(parts)


async def watch(args: argparse.Namespace, port: str, live: LiveView | None = None) -> None:
    link = VehicleLink(port, args.baud, key=signing_key(args))
    await link.open()
    if live is not None:
        link.add_wire_listener(FoxgloveRecord(None, live.context).wire)
        # said once the channels are made: the Foxglove server advertises a channel before
        # it takes subscriptions to it, and a client that subscribed to /pose/measured as
        # soon as it was advertised was answered "Unknown channel ID" (1 run in 12)
        print(f"Foxglove live view: connect to {live.url}", flush=True)
    try:
        info = await link.handshake()
        print(vehicle_line(info, port), flush=True)
        if args.status_ms is not None:
            await link.expect_ok(p.SetRate(p.MsgType.STATUS, args.status_ms))
        if args.pose_ms is not None:
            await link.expect_ok(p.SetRate(p.MsgType.POSE, args.pose_ms))
        # vehicle time is known from the first STATUS or POSE on (the clock adopted from
        # HELLO_ACK starts unsynced): lines are timed on it
        while not link.clock.synced:
            if link.error is not None:
                raise link.error
            await asyncio.sleep(0.01)
        start = link.clock.now()
        k = 0
        shown: tuple[p.Status | None, p.Pose | None] = (None, None)
        while args.seconds is None or k * args.every < args.seconds:
            k += 1
            await link.clock.sleep_until(start + k * args.every)
            if link.error is not None:
                raise link.error
            # each STATUS and POSE is shown once: an old one would pass for news
            status = link.status if link.status is not shown[0] else None
            pose = link.pose if link.pose is not shown[1] else None
            print(status_line(status, pose, link.counters()), flush=True)
            shown = (link.status, link.pose)
    finally:
        counters = link.counters()
        await link.close(zero_motors=False)  # it commanded nothing, and leaves it so
        print("link: " + ", ".join(f"{k} {v}" for k, v in counters.items()), flush=True)


def run(args: argparse.Namespace) -> int:
    """Watch until --seconds or Ctrl-C (the usual end of a watch: exit 0, counters shown)."""
    live = None
    if args.foxglove is not None:
        try:
            live = LiveView.start(args.foxglove, "watch", args.foxglove_host)
        except SessionError as err:
            print(f"scamp-station watch: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        if args.port is not None:
            asyncio.run(watch(args, args.port, live))
            return 0
        with SimProcess("--time-scale", str(args.time_scale), *key_words(args)) as sim:
            asyncio.run(watch(args, sim.port, live))
    except KeyboardInterrupt:
        pass
    finally:
        if live is not None:
            live.stop()
    return 0
