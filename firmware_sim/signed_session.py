"""The vehicle's side of signed sessions (docs/protocol.md, "Signed sessions").

`VehicleSigning` sits between the emulator's framer and its handlers: each good-CRC frame
goes through `incoming`, which returns it as version 1 carries it (tag taken off) or None for
an authentication failure (counted; no answer, no effect, the counter unmoved); each frame
the vehicle sends is signed by `sender_for`. A new HELLO_SIGNED opens a second session that
takes over only once a station frame verifies under it, so a replayed or forged HELLO_SIGNED
cannot end the running one.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import protocol as p
from protocol.framing import Direction


@dataclass(slots=True)
class Session:
    """One signed session: what the vehicle signs with, and what it verifies with."""

    sender: p.SignedSender
    receiver: p.SignedReceiver

    @classmethod
    def under(cls, session_key: bytes) -> Session:
        return cls(
            p.SignedSender(session_key, Direction.VEHICLE_TO_STATION),
            p.SignedReceiver(session_key, Direction.STATION_TO_VEHICLE),
        )


class VehicleSigning:
    """A vehicle holding `key` (as `key_id`, or none), taking unsigned stations unless
    `require_signed`."""

    def __init__(
        self,
        key: bytes | None,
        key_id: int,
        require_signed: bool,
        nonce: Callable[[int], bytes] = os.urandom,
    ) -> None:
        self._key = key
        self.key_id = key_id
        self.require_signed = require_signed
        self._nonce = nonce  # 64 fresh random bits a handshake: a nonce never repeats
        self.session: Session | None = None
        self.pending: Session | None = None  # a new handshake's, until a frame verifies
        self.auth_failures = 0

    def holds(self, key_id: int) -> bool:
        return self._key is not None and key_id == self.key_id

    def open(self, station_nonce: bytes) -> tuple[Session, bytes]:
        """A HELLO_SIGNED under the key it holds: the new session and the vehicle's nonce.
        With none running it is in force at once; otherwise it waits as `pending`."""
        assert self._key is not None
        vehicle_nonce = self._nonce(p.NONCE_BYTES)
        new = Session.under(p.session_key(self._key, station_nonce, vehicle_nonce))
        if self.session is None:
            self.session = new
        else:
            self.pending = new
        return new, vehicle_nonce

    def incoming(self, frame: p.Frame) -> p.Frame | None:
        """The frame to handle, or None: an authentication failure, counted."""
        if frame.type == p.MsgType.HELLO_SIGNED:
            return frame  # never signed: a handshake, whoever sent it
        if self.pending is not None:
            verified = self.pending.receiver.verify(frame)
            if verified is not None:  # the station's first frame under the new key
                self.session, self.pending = self.pending, None
                return verified.frame
        if self.session is not None:
            verified = self.session.receiver.verify(frame)
            if verified is not None:
                return verified.frame
            if frame.type == p.MsgType.HELLO:
                # a plain HELLO: answered (ACK DENIED where signing is required); a vehicle
                # that takes unsigned stations ends the session for it
                if not self.require_signed:
                    self.session = self.pending = None
                return frame
        elif frame.type == p.MsgType.HELLO or not self.require_signed:
            return frame  # no session: version 1 (a plain HELLO is answered DENIED if required)
        self.auth_failures += 1
        return None

    @property
    def sender(self) -> p.SignedSender | None:
        """Who signs the vehicle's frames: the running session's (HELLO_ACK_SIGNED aside,
        signed under its own new session), or nobody outside a session."""
        return self.session.sender if self.session is not None else None
