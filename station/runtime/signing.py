"""The station's side of signed sessions (docs/protocol.md, "Signed sessions").

`StationSigning` makes the handshake's HELLO_SIGNED, checks HELLO_ACK_SIGNED's tag under the
session key its nonce and the vehicle's give, then signs every frame the station sends and
verifies every frame it receives; what does not verify is counted (`auth_failures`) and
never delivered. Where the handshake fails it says why in one line (`SigningRefused`).
"""

from __future__ import annotations

import os

import protocol as p
from protocol.framing import Direction
from scamp_cli.keys import SigningKey


class SigningRefused(p.LinkError):
    """The vehicle would not, or could not, open a signed session with this key: nothing
    started (exit 2)."""


class StationSigning:
    def __init__(self, key: SigningKey) -> None:
        self._key = key
        self._station_nonce: bytes | None = None  # a handshake under way
        self.sender: p.SignedSender | None = None
        self.receiver: p.SignedReceiver | None = None
        self.auth_failures = 0
        self.bad_hello_ack = False  # a HELLO_ACK_SIGNED whose tag did not verify

    @property
    def key_id(self) -> int:
        return self._key.key_id

    @property
    def in_session(self) -> bool:
        return self.sender is not None

    def hello(self) -> p.HelloSigned:
        """A new handshake, with a fresh nonce: the running session (if any) ends here."""
        self._station_nonce = os.urandom(p.NONCE_BYTES)
        self.sender = self.receiver = None
        self.bad_hello_ack = False
        return p.HelloSigned(p.PROTOCOL_VERSION, self._key.key_id, self._station_nonce)

    def incoming(self, frame: p.Frame) -> p.Frame | None:
        """The frame to decode, or None: an authentication failure, counted."""
        if frame.type == p.MsgType.HELLO_ACK_SIGNED and self._station_nonce is not None:
            opened = self._open(frame)
            if opened is not None:
                return opened
        elif self.receiver is not None:
            verified = self.receiver.verify(frame)
            if verified is not None:
                return verified.frame
        else:
            return frame  # no session yet: the vehicle's answer to HELLO_SIGNED is unsigned
        self.auth_failures += 1
        return None

    def _open(self, frame: p.Frame) -> p.Frame | None:
        assert self._station_nonce is not None
        payload = frame.payload[: -p.TAG_BYTES]
        try:
            answer = p.HelloAckSigned.unpack(payload)
        except p.ProtocolError:
            self.bad_hello_ack = True
            return None
        session = p.session_key(self._key.key, self._station_nonce, answer.nonce)
        receiver = p.SignedReceiver(session, Direction.VEHICLE_TO_STATION)
        verified = receiver.verify(frame)
        if verified is None:
            self.bad_hello_ack = True
            return None
        receiver.last = verified.counter
        self.receiver = receiver
        self.sender = p.SignedSender(session, Direction.STATION_TO_VEHICLE)
        self._station_nonce = None
        return verified.frame

    def refused(self, port: str, answer: p.Message | p.Undecodable | None) -> SigningRefused:
        """Why the handshake failed, in one line."""
        key = f"key id {self._key.key_id} ({self._key.path})"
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
