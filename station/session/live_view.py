"""The session served live to Foxglove: a WebSocket server on localhost on the Context the
session's channels log to, so that a connected app sees what session.mcap records, as it
is recorded. With nobody connected the server has nothing to send."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import foxglove
from foxglove.websocket import WebSocketServer

from scamp_cli import tcp_port

from .config import SessionError

HOST = "127.0.0.1"
DEFAULT_PORT = 8765  # Foxglove's own default


@dataclass
class LiveView:
    context: foxglove.Context
    server: WebSocketServer

    @classmethod
    def start(cls, port: int, name: str) -> LiveView:
        """A server on `port` (0: any free one). A port that cannot be had is one line."""
        if not 0 <= port <= 65535:
            raise SessionError(f"--foxglove port {port} is not a port number (0..65535)")
        context = foxglove.Context()
        try:
            server = foxglove.start_server(
                name=f"scamp-station: {name}", host=HOST, port=port, context=context
            )
        except RuntimeError as err:  # FoxgloveError: Failed to bind port: ...
            reason = str(err).split(": ", 1)[-1]
            raise SessionError(
                f"cannot serve the Foxglove live view on {HOST}:{port}: {reason} (another "
                "Foxglove server there? try --foxglove 0 for any free port)"
            ) from None
        return cls(context, server)

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{HOST}:{self.port}"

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
