"""The session served live to Foxglove: a WebSocket server on localhost on the Context the
session's channels log to, so that a connected app sees what session.mcap records, as it
is recorded. With nobody connected the server has nothing to send."""

from __future__ import annotations

import argparse
import ipaddress
import sys
from dataclasses import dataclass

import foxglove
from foxglove.websocket import WebSocketServer

from scamp_cli import tcp_port

from ..spec.config import SessionError

HOST = "127.0.0.1"
DEFAULT_PORT = 8765  # Foxglove's own default


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass
class LiveView:
    context: foxglove.Context
    server: WebSocketServer
    host: str = HOST

    @classmethod
    def start(cls, port: int, name: str, host: str = HOST) -> LiveView:
        """A server on `port` (0: any free one) of `host` (loopback unless the operator says
        otherwise, and then warned: the view is neither encrypted nor authenticated). A port
        that cannot be had is one line."""
        if not 0 <= port <= 65535:
            raise SessionError(f"--foxglove port {port} is not a port number (0..65535)")
        context = foxglove.Context()
        try:
            server = foxglove.start_server(
                name=f"scamp-station: {name}", host=host, port=port, context=context
            )
        except RuntimeError as err:  # FoxgloveError: Failed to bind port: ...
            reason = str(err).split(": ", 1)[-1]
            raise SessionError(
                f"cannot serve the Foxglove live view on {host}:{port}: {reason} (another "
                "Foxglove server there? try --foxglove 0 for any free port)"
            ) from None
        if not is_loopback(host):
            print(
                f"warning: the Foxglove live view listens on {host}, not loopback: anyone who "
                "can reach it sees every frame and pose (it is neither encrypted nor "
                "authenticated)",
                file=sys.stderr,
                flush=True,
            )
        return cls(context, server, host)

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def stop(self) -> None:
        self.server.stop()


def add_foxglove_argument(ap: argparse.ArgumentParser) -> None:
    ap.add_argument(
        "--foxglove",
        type=tcp_port,
        nargs="?",
        const=DEFAULT_PORT,
        metavar="PORT",
        help=f"serve the session live to Foxglove on ws://{HOST}:PORT (default port "
        f"{DEFAULT_PORT}; 0: any free port, said at the start) while it runs",
    )
    ap.add_argument(
        "--foxglove-host",
        default=HOST,
        metavar="HOST",
        help=f"the address the live view listens on (default {HOST}, loopback: another "
        "address is warned about, as anyone who reaches it sees the session)",
    )
