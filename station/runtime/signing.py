"""The station's side of signed sessions (docs/protocol.md, "Signed sessions"): the
session itself is protocol.signing.StationSide; here, why a handshake failed, in one line."""

from __future__ import annotations

import protocol as p
from protocol.signing import StationSide
from scamp_cli.keys import SigningKey


class SigningRefused(p.LinkError):
    """The vehicle would not, or could not, open a signed session with this key: nothing
    started (exit 2)."""


class StationSigning(StationSide):
    def __init__(self, key: SigningKey) -> None:
        super().__init__(key.key, key.key_id)
        self.path = key.path

    def refused(self, port: str, answer: p.Message | p.Undecodable | None) -> SigningRefused:
        """Why the handshake failed, in one line."""
        key = f"key id {self.key_id} ({self.path})"
        if self.bad_hello_ack:
            return SigningRefused(
                f"the vehicle on {port} answered HELLO_SIGNED, but its HELLO_ACK_SIGNED does "
                f"not verify under {key}: it holds another key, or another party answered"
            )
        if isinstance(answer, p.Ack) and answer.result is p.Result.DENIED:
            return SigningRefused(
                f"the vehicle on {port} refused a signed session under {key} (ACK DENIED): "
                "it does not hold that key"
            )
        if isinstance(answer, p.Ack) and answer.result is p.Result.UNKNOWN_TYPE:
            return SigningRefused(
                f"the vehicle on {port} does not know signed sessions (it answered "
                "HELLO_SIGNED with UNKNOWN_TYPE): fly it without --key, on a line no one "
                "else can reach"
            )
        return SigningRefused(f"no answer from {port} to HELLO_SIGNED under {key} in 3 tries")
